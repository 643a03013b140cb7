"""The failsafe action: what the thrusters do once the pilot's input is lost (``FS_ACTION``).

The pilot-input failsafe itself (`ThrustControl`: input older than ``FS_TIMEOUT`` moves no
thruster) decides *when*; this module decides *what*:

- ``FS_ACTION`` 0, neutral (the default): every thruster at neutral at once.
- ``FS_ACTION`` 1, hold depth: when the failsafe trips while armed and the assists have a valid
  depth and attitude, the assists' DEPTH HOLD is engaged with the sticks centred and a zero pilot
  wrench (`DaemonAssists.hold_depth_for_failsafe`). The command is then the assists' own,
  computed from the sensors each cycle; nothing of the input that timed out goes into it.
  Neutral instead, at once: without a depth source (DEPTH HOLD refused); when the depth or
  attitude goes stale during the hold (the assists drop to MANUAL) or the mode is changed away
  from DEPTH HOLD; ``FS_HOLD_S`` after the loss; ``FS_ACTION`` set to 0; on disarm; when the
  daemon stops.

When the pilot's input comes back the pilot drives again, in DEPTH HOLD: the mode stays, as
after ArduSub's own "Enter Depth Hold" failsafe action, which runs once when its failsafe
triggers and leaves the mode to the pilot afterwards (ArduSub's Safety Setup page,
bluerobotics/ardusub-gitbook ``reference/ardusub/safety-setup-page.md``).
"""

from __future__ import annotations

from service.assist import AssistMode
from service.config.values import FailsafeAction
from service.daemon.assists import DaemonAssists

__all__ = ["FailsafeHold"]


class FailsafeHold:
    """The failsafe action in force and, while it holds depth, since when."""

    def __init__(self, action: FailsafeAction, hold_s: float) -> None:
        self.action = action
        self.hold_s = hold_s  # FS_HOLD_S
        self._since_s: float | None = None

    @property
    def active(self) -> bool:
        """Holding depth for a failsafe (or about to find it ended)."""
        return self._since_s is not None

    @property
    def doing(self) -> str:
        """What the thrusters do now, for the pilot ("thrusters neutral" / "holding depth")."""
        return "holding depth" if self._since_s is not None else "thrusters neutral"

    def on_lost(self, now_s: float, armed: bool, assists: DaemonAssists) -> bool:
        """The failsafe tripped at ``now_s``: whether the assists hold depth (else neutral)."""
        self._since_s = None
        if self.action is FailsafeAction.DEPTH_HOLD and armed \
                and assists.hold_depth_for_failsafe(now_s):
            self._since_s = now_s
        return self._since_s is not None

    def holding(self, now_s: float, mode: AssistMode) -> bool:
        """Whether the hold goes on at ``now_s`` with the assists in ``mode``."""
        since = self._since_s
        return (since is not None and self.action is FailsafeAction.DEPTH_HOLD
                and mode is AssistMode.DEPTH_HOLD and now_s - since <= self.hold_s)

    def ended(self, now_s: float, mode: AssistMode) -> str | None:
        """Why a hold in force ends now (then it is over), or None."""
        since = self._since_s
        if since is None or self.holding(now_s, mode):
            return None
        self._since_s = None
        if self.action is not FailsafeAction.DEPTH_HOLD:
            return "Failsafe: FS_ACTION 0, thrusters neutral"
        if mode is not AssistMode.DEPTH_HOLD:
            return f"Failsafe: {mode.label}, thrusters neutral"
        return f"Failsafe: held depth {self.hold_s:g} s, thrusters neutral"

    def cancel(self) -> None:
        """Neutral from now on (disarm, stop, the pilot's input back)."""
        self._since_s = None
