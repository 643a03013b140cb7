"""The failsafe action: what the thrusters do when the pilot's input is lost (``FS_ACTION``).

``FS_TIMEOUT`` (when the failsafe trips) and ``FS_HOLD_S`` (how long a depth hold lasts) are
seeded parameters with fixed ranges, declared in `service.params.table`; the behaviour is
`service.daemon.failsafe`'s.
"""

from __future__ import annotations

import enum

from service.params.effect import Effect
from service.params.registry import ParamSpec

__all__ = ["FS_ACTION", "FailsafeAction", "failsafe_action_spec"]

FS_ACTION = "FS_ACTION"


class FailsafeAction(enum.Enum):
    """What the failsafe does (config key ``failsafe.action``, parameter FS_ACTION)."""

    NEUTRAL = "neutral"  # every thruster at neutral at once
    DEPTH_HOLD = "depth_hold"  # the assists hold depth, sticks centred; neutral without depth

    @property
    def code(self) -> int:
        """The FS_ACTION value."""
        return 0 if self is FailsafeAction.NEUTRAL else 1

    @classmethod
    def of_code(cls, value: float) -> FailsafeAction:
        """The action of a FS_ACTION value (0 or 1)."""
        return cls.DEPTH_HOLD if int(value) == 1 else cls.NEUTRAL


def failsafe_action_spec(action: FailsafeAction) -> ParamSpec:
    """FS_ACTION, defaulting to ``action`` (the config's ``failsafe.action``)."""
    return ParamSpec(FS_ACTION, action.code, 0, 1,
                     "Failsafe action: 0 neutral, 1 hold depth (neutral without a depth source)",
                     choices={a.code: a.value for a in FailsafeAction}, effect=Effect.FAILSAFE)
