"""When the command in force goes to the autopilot: at once on new input, on deadlines between.

* New pilot input is sent at once (latency), unless the frames of the last moments used up
  the budget: a token bucket of `OUT_MAX_HZ` frames per second holding at most `BURST`. Input
  over the budget goes out when the next token comes, as the newest command then in force (a
  1,000 Hz input stream becomes `OUT_MAX_HZ` frames per second, each the latest input, instead
  of more than a serial autopilot link carries).
* Input that changes nothing (a held stick streamed at 1,000 Hz, a joystick's noise: every
  thruster's PWM within `NEAR_US` of the last frame's) is not news and never takes the budget's
  last token: it goes at once only while a token is spare beyond the one kept for news, else
  the refresh carries it. A real stick change after a held stick then finds its token and goes
  out at once, not in the next budget slot (up to 1/`OUT_MAX_HZ`).
* The refresh repeats the command in force so that the autopilot's override (and our script's
  hold) never lapses. It is due one period (1/`OUT_RATE_HZ`) after the last frame, and
  `INPUT_GRACE` periods after a frame sent for new input: a pilot at the refresh rate, with
  its jitter, then sets the pace alone instead of getting a refresh frame between two of its
  own (a 50 Hz pilot plus a 50 Hz refresh made about 97 frames per second). The refresh itself
  is never held back by the budget: `OUT_RATE_HZ` is the floor, `OUT_MAX_HZ` caps what input
  adds.
* Deadlines, not sleeps: an idle refresh at 50 Hz is due 20 ms after the previous deadline, not
  after the previous wake-up, so it keeps 50 Hz whatever the wake-up latency; after a stall it
  restarts from now (no burst of catch-up frames).

Pure logic on a caller-supplied monotonic clock (seconds); `ThrustControl` does the sending.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["BURST", "INPUT_GRACE", "NEAR_US", "OutputPacer"]

BURST = 3.0  # frames the budget can hold: a pilot's bunched frames pass without waiting
INPUT_GRACE = 1.5  # refresh periods after an input frame before the refresh is due
NEAR_US = 5  # a command this close to the last frame's on every thruster (µs) is not news
_NEWS_RESERVE = 1.0  # tokens that input which is not news leaves for news
_EARLY_S = 0.0005  # a timer that fires this close before its deadline counts as on time


class OutputPacer:
    """Deadlines and budget of the frames sent to the autopilot."""

    def __init__(self, refresh_hz: float, max_hz: float, now_s: float) -> None:
        self.period_s = 1.0 / refresh_hz
        self.max_hz = max_hz
        self._tokens = BURST
        self._tokens_s = now_s
        self.refresh_due_s = now_s + self.period_s
        self._sent_pwm_us: Sequence[int] | None = None  # the last frame's PWMs, if known

    def set_rates(self, refresh_hz: float, max_hz: float) -> None:
        """New `OUT_RATE_HZ` / `OUT_MAX_HZ` (from the next frame on)."""
        self.period_s = 1.0 / refresh_hz
        self.max_hz = max_hz

    def _refill(self, now_s: float) -> float:
        tokens = self._tokens + (now_s - self._tokens_s) * self.max_hz
        self._tokens = tokens if tokens < BURST else BURST
        self._tokens_s = now_s
        return self._tokens

    def input_send_at(self, now_s: float, pwm_us: Sequence[int] | None = None) -> float | None:
        """When a frame for new input commanding `pwm_us` may go: `now_s`, or when the next
        token comes; None when it is not news (within `NEAR_US` of the last frame) and no token
        is spare: the refresh carries it. `pwm_us` None: news."""
        tokens = self._refill(now_s)
        if pwm_us is not None and self._is_repeat(pwm_us):
            return now_s if tokens >= 1.0 + _NEWS_RESERVE else None
        if tokens >= 1.0:
            return now_s
        return now_s + (1.0 - tokens) / self.max_hz

    def _is_repeat(self, pwm_us: Sequence[int]) -> bool:
        last = self._sent_pwm_us
        if last is None or len(last) != len(pwm_us):
            return False
        for a, b in zip(pwm_us, last, strict=True):
            if a - b > NEAR_US or b - a > NEAR_US:
                return False
        return True

    def sent_input(self, now_s: float, pwm_us: Sequence[int] | None = None) -> None:
        """A frame for new input (or a command that must go at once, e.g. neutral) went out,
        commanding `pwm_us` (None: not known, the next input is news whatever it is)."""
        tokens = self._refill(now_s) - 1.0
        self._tokens = tokens if tokens > 0.0 else 0.0
        self.refresh_due_s = now_s + INPUT_GRACE * self.period_s
        self._sent_pwm_us = pwm_us

    def refresh_due(self, now_s: float) -> bool:
        """Whether the refresh is due at `now_s`."""
        return now_s >= self.refresh_due_s - _EARLY_S

    def sent_refresh(self, now_s: float, pwm_us: Sequence[int] | None = None) -> None:
        """The refresh went out at `now_s` commanding `pwm_us` (called when `refresh_due`)."""
        self._sent_pwm_us = pwm_us
        tokens = self._refill(now_s) - 1.0
        self._tokens = tokens if tokens > 0.0 else 0.0
        deadline = self.refresh_due_s
        # the next deadline follows the last one (no drift), unless a stall made it stale
        base = deadline if now_s - deadline < self.period_s else now_s
        self.refresh_due_s = base + self.period_s
