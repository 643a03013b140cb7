"""Arming state of the thrust allocator (disarmed = neutral thrust, whatever the sticks say).

Two sources can change it: MAV_CMD_COMPONENT_ARM_DISARM addressed to our component, and, when
`arming.follow_autopilot` is set, the armed bit (MAV_MODE_FLAG_SAFETY_ARMED) of the autopilot's
HEARTBEAT. Following acts on transitions only, so a command still works between heartbeats.
"""

from __future__ import annotations

__all__ = ["Arming"]


class Arming:
    """Armed/disarmed, with the autopilot's last reported state for edge detection."""

    def __init__(self, armed: bool = False) -> None:
        self.armed = armed
        self._autopilot_armed: bool | None = None

    def command(self, arm: bool) -> bool:
        """Apply an arm/disarm command; returns whether the state changed."""
        changed = arm != self.armed
        self.armed = arm
        return changed

    def follow(self, autopilot_armed: bool) -> bool:
        """Mirror the autopilot's armed bit on its transitions; returns whether we changed."""
        previous = self._autopilot_armed
        self._autopilot_armed = autopilot_armed
        if previous == autopilot_armed:
            return False
        return self.command(autopilot_armed)
