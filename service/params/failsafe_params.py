"""The failsafe action's parameter ``FS_ACTION``: what the thrusters do when the pilot's input is
lost (the action itself, `FailsafeAction`, is a configuration value: `service.config.values`).

``FS_TIMEOUT`` (when the failsafe trips) and ``FS_HOLD_S`` (how long a depth hold lasts) are
seeded parameters with fixed ranges, declared in `service.params.table`; the behaviour is
`service.daemon.failsafe`'s.
"""

from __future__ import annotations

from service.config.values import FailsafeAction
from service.params.effect import Effect
from service.params.registry import ParamSpec

__all__ = ["FS_ACTION", "failsafe_action_spec"]

FS_ACTION = "FS_ACTION"


def failsafe_action_spec(action: FailsafeAction) -> ParamSpec:
    """FS_ACTION, defaulting to ``action`` (the config's ``failsafe.action``)."""
    return ParamSpec(FS_ACTION, action.code, 0, 1,
                     "Failsafe action: 0 neutral, 1 hold depth (neutral without a depth source)",
                     choices={a.code: a.value for a in FailsafeAction}, effect=Effect.FAILSAFE)
