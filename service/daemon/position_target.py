"""A commanded depth from SET_POSITION_TARGET_GLOBAL_INT or _LOCAL_NED: what it asks, or why not.

ArduSub in ALT_HOLD takes the altitude of SET_POSITION_TARGET_GLOBAL_INT (86) as its depth
target: unless the type_mask's Z_IGNORE bit is set, ``pos_control.set_pos_desired_U_cm(alt·100)``
and nothing else of the message (``ArduSub/GCS_MAVLink_Sub.cpp``,
``GCS_MAVLINK_Sub::handle_message``, ArduPilot master 2025); SET_POSITION_TARGET_LOCAL_NED (84)
it takes only in GUIDED and AUTO. DEPTH HOLD here takes the z of both, and nothing else of them
(the other fields are not acted on, whatever the type_mask says of them). Stricter than ArduSub,
which reads ``alt`` in any frame, the frame must say where the value is measured from:

- GLOBAL_INT in MAV_FRAME_GLOBAL_RELATIVE_ALT (3) or _RELATIVE_ALT_INT (6), alt above home
  (at the surface): depth = −alt;
- LOCAL_NED in MAV_FRAME_LOCAL_NED (1), z down from the origin (at the surface): depth = z;
- LOCAL_NED in MAV_FRAME_LOCAL_OFFSET_NED (7) or MAV_FRAME_BODY_OFFSET_NED (9), z down from
  where the vehicle is: depth = depth now + z.

Mean-sea-level and terrain frames (0, 5, 10, 11) and the body frames whose z is not vertical
(8, 12) are refused: our depth is measured from the surface pressure, not from either. The
checks here need no state; the mode, the depth in force and the range are the caller's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from mavlink_bridge import mavlink2
from mavlink_bridge.counters import Counters

__all__ = ["POSITION_TARGETS", "DepthRequest", "PositionTargetCounters", "depth_request"]

POSITION_TARGETS = frozenset(("SET_POSITION_TARGET_GLOBAL_INT", "SET_POSITION_TARGET_LOCAL_NED"))

_Z_IGNORE = int(mavlink2.POSITION_TARGET_TYPEMASK_Z_IGNORE)  # bit 2 (4)
_GLOBAL_RELATIVE = frozenset((int(mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT),
                              int(mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)))
_LOCAL_ABSOLUTE = frozenset((int(mavlink2.MAV_FRAME_LOCAL_NED),))
_LOCAL_OFFSET = frozenset((int(mavlink2.MAV_FRAME_LOCAL_OFFSET_NED),
                           int(mavlink2.MAV_FRAME_BODY_OFFSET_NED)))


@dataclass
class PositionTargetCounters(Counters):
    """SET_POSITION_TARGET_* from the pilot's ground station, by outcome.

    Attributes:
        accepted: a depth target given to DEPTH HOLD.
        not_ours: addressed to another component (the autopilot's: forwarded, not acted on).
        z_ignored: the type_mask's Z_IGNORE bit set: nothing for the depth loop.
        bad_frame: a frame whose z or alt is not measured from the surface or from here.
        bad_value: z or alt not finite, or the depth outside [0, the deepest valid depth].
        wrong_mode: not in DEPTH HOLD.
        no_depth: no valid depth to go from.
        disengaged: disarmed or in failsafe (the loops are relaxed).
    """

    accepted: int = 0
    not_ours: int = 0
    z_ignored: int = 0
    bad_frame: int = 0
    bad_value: int = 0
    wrong_mode: int = 0
    no_depth: int = 0
    disengaged: int = 0


@dataclass(frozen=True)
class DepthRequest:
    """What one message asks of the depth loop: a depth (m, down), or from here when
    ``relative``; ``refused`` names the counter of the reason it asks nothing usable."""

    value_m: float = math.nan
    relative: bool = False
    refused: str = ""
    detail: str = ""

    def depth_m(self, now_m: float) -> float:
        """The absolute depth asked for, the vehicle being at ``now_m`` (m, down)."""
        return now_m + self.value_m if self.relative else self.value_m


def depth_request(msg: Any) -> DepthRequest:
    """The depth a SET_POSITION_TARGET_GLOBAL_INT or _LOCAL_NED asks for (see the module doc)."""
    if int(msg.type_mask) & _Z_IGNORE:
        return DepthRequest(refused="z_ignored", detail="z ignored by its type_mask")
    frame = int(msg.coordinate_frame)
    if msg.get_type() == "SET_POSITION_TARGET_GLOBAL_INT":
        known, value, relative = frame in _GLOBAL_RELATIVE, -float(msg.alt), False
    else:
        relative = frame in _LOCAL_OFFSET
        known, value = relative or frame in _LOCAL_ABSOLUTE, float(msg.z)
    if not known:
        return DepthRequest(refused="bad_frame", detail=f"frame {frame} not supported")
    if not math.isfinite(value):
        return DepthRequest(refused="bad_value", detail=f"depth {value} not finite")
    return DepthRequest(value_m=value, relative=relative)
