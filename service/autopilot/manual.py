"""The pilot's MANUAL_CONTROL, passed on to the autopilot so its joystick buttons keep working.

The daemon consumes MANUAL_CONTROL (it allocates the sticks itself), so without this ArduSub
would never see the pilot's buttons (arm, modes, lights, camera tilt, gripper: ArduSub's
``BTNn_FUNCTION``). Each accepted MANUAL_CONTROL is re-encoded **as from its original sender**
(its system and component id and sequence number: ArduSub takes MANUAL_CONTROL only from
``MAV_GCS_SYSID``) with

* the buttons the daemon owns (`pilot.buttons`, `service.daemon.buttons`) cleared, and
* the sticks, by `autopilot.fallback`: ``neutral`` sends centred sticks (x, y, r, s, t 0, z 500),
  so ArduSub's own mixer never gets live sticks from us and has nothing to fly with if it ever
  drives the thrusters; ``autopilot`` sends them as received, so ArduSub's mixer flies the
  pilot's sticks whenever our commands lapse (the script's ``RVA_FALLBACK`` = 1).

Hot path: one list of field values, a few stores, one struct pack; no message object.
"""

from __future__ import annotations

from dataclasses import dataclass
from operator import attrgetter
from typing import Any

from mavlink_bridge import FrameEncoder, MavlinkEndpoint, mavlink2
from mavlink_bridge.counters import Counters
from service.config.daemon_config import Fallback

__all__ = ["ManualForwardCounters", "ManualForwarder"]

_MANUAL = mavlink2.MAVLink_manual_control_message
_FIELDS = tuple(_MANUAL.fieldnames)
_X, _Y, _Z, _R = (_FIELDS.index(n) for n in ("x", "y", "z", "r"))
_BUTTONS, _BUTTONS2 = _FIELDS.index("buttons"), _FIELDS.index("buttons2")
_S, _T = _FIELDS.index("s"), _FIELDS.index("t")
_Z_NEUTRAL = 500  # ArduSub reads z as 0..1000 with 500 centred
_GET_ALL = attrgetter(*_FIELDS)


@dataclass
class ManualForwardCounters(Counters):
    """MANUAL_CONTROL passed on to the autopilot."""

    forwarded: int = 0
    buttons_masked: int = 0  # frames in which an owned button was pressed (and cleared)


class ManualForwarder:
    """Re-encodes the pilot's MANUAL_CONTROL for the autopilot."""

    def __init__(self, fallback: Fallback, owned: int = 0) -> None:
        """`owned`: the daemon's buttons as a 32-bit mask (`service.pilot.buttons.owned_mask`)."""
        self.fallback = fallback
        self.neutral_sticks = fallback is Fallback.NEUTRAL
        self._keep = ~owned & 0xFFFF  # buttons 0..15
        self._keep2 = ~(owned >> 16) & 0xFFFF  # buttons 16..31 (buttons2)
        self._owned = owned
        self._encoder = FrameEncoder(_MANUAL)
        self.counters = ManualForwardCounters()

    def values(self, msg: Any) -> list[Any]:
        """The field values to send for `msg` (field order)."""
        values = list(_GET_ALL(msg))
        if self.neutral_sticks:
            values[_X] = values[_Y] = values[_R] = 0
            values[_Z] = _Z_NEUTRAL
            values[_S] = values[_T] = 0
        if self._owned:
            buttons, buttons2 = values[_BUTTONS], values[_BUTTONS2]
            if buttons & ~self._keep or buttons2 & ~self._keep2:
                self.counters.buttons_masked += 1
            values[_BUTTONS] = buttons & self._keep
            values[_BUTTONS2] = buttons2 & self._keep2
        return values

    def forward(self, msg: Any, endpoint: MavlinkEndpoint) -> None:
        """Send `msg`'s buttons (and sticks, by the fallback) to the autopilot as its sender."""
        endpoint.send_fields_as(self._encoder, self.values(msg), msg.get_srcSystem(),
                                msg.get_srcComponent(), msg.get_seq())
        self.counters.forwarded += 1
