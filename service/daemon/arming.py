"""Arming state of the thrust allocator (disarmed = neutral thrust, whatever the sticks say).

Two sources can change it: MAV_CMD_COMPONENT_ARM_DISARM addressed to our component, and, when
`arming.follow_autopilot` is set (always in the script output mode), the armed bit
(MAV_MODE_FLAG_SAFETY_ARMED) of the autopilot's HEARTBEAT. Following acts on transitions only,
so a command still works between heartbeats; whether an autopilot arm is followed is the
caller's decision (`observe` reports it, the preflight gate decides).
"""

from __future__ import annotations

__all__ = ["Arming"]


class Arming:
    """Armed/disarmed, with the autopilot's last reported state for edge detection."""

    def __init__(self, armed: bool = False) -> None:
        self._armed = armed
        self._autopilot_armed: bool | None = None

    @property
    def armed(self) -> bool:
        """Whether thrust may follow the pilot (changed by `command` and `follow` only)."""
        return self._armed

    def command(self, arm: bool) -> bool:
        """Apply an arm/disarm command; returns whether the state changed."""
        changed = arm != self._armed
        self._armed = arm
        return changed

    def observe(self, autopilot_armed: bool) -> bool:
        """Record the autopilot's armed bit; True on a transition (a first report counts only
        when it says armed: a disarmed autopilot at start must not disarm a bench set-up)."""
        previous = self._autopilot_armed
        self._autopilot_armed = autopilot_armed
        if previous is None:
            return autopilot_armed
        return previous != autopilot_armed

    @property
    def autopilot_armed(self) -> bool | None:
        """The autopilot's armed bit as last reported (None: never)."""
        return self._autopilot_armed

    def follow(self, autopilot_armed: bool) -> bool:
        """Mirror the autopilot's armed bit on its transitions; returns whether we changed."""
        previous = self._autopilot_armed
        self._autopilot_armed = autopilot_armed
        if previous == autopilot_armed:
            return False
        return self.command(autopilot_armed)
