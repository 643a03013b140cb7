"""Input shaping: a per-DOF slew limit on the pilot's demanded wrench, before the allocation.

The pilot mapping (`service.pilot.mapping`) turns a slammed stick into a step of the demanded
wrench; with a slew limit the demand handed to the allocator moves towards the stick's at no more
than ``rate[i] · full_stick[i]`` per second, where ``rate[i]`` is parameter ``SLEW_X`` ..
``SLEW_N`` (fraction of the full-stick wrench per second: 2 goes from rest to full stick in
0.5 s; 0 = that DOF unlimited, the default). The limit acts both ways (a released stick ramps
down as well), and the demand advances on every output cycle, not only when a frame arrives.

Neutral is never slewed: whenever the command is neutral (disarmed, pilot-input failsafe,
shutdown) the daemon calls :meth:`SlewLimiter.reset`, which puts the shaped demand at zero at
once, so the next demand ramps up from zero (what the thrusters are doing), never from the
demand in force before the neutral.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["MAX_STEP_S", "SlewLimiter"]

MAX_STEP_S = 0.25
"""A longer gap between two shaping steps advances the demand as this much time (s): a stalled
loop does not let the demand jump."""


class SlewLimiter:
    """The shaped demand (N, N·m) and the per-DOF slew limits; plain floats (the hot path)."""

    def __init__(self, full_stick: Sequence[float]) -> None:
        """``full_stick``: the full-stick wrench per DOF [X Y Z K M N] (N, N·m)."""
        if len(full_stick) != 6:
            raise ValueError(f"full_stick: six values, got {len(full_stick)}")
        self.full_stick = tuple(float(v) for v in full_stick)
        self._rate_per_s = [0.0] * 6  # fraction of full stick per second; 0: unlimited
        self._step = [math.inf] * 6  # N (N·m) per second
        self._active = False
        self._out = [0.0] * 6
        self._last_s: float | None = None

    @property
    def active(self) -> bool:
        """Some DOF is limited."""
        return self._active

    @property
    def rates_per_s(self) -> tuple[float, ...]:
        """The limits in force, fraction of full stick per second (0: unlimited)."""
        return tuple(self._rate_per_s)

    def set_rate(self, dof: int, rate_per_s: float) -> None:
        """Limit DOF ``dof`` (0 = X .. 5 = N) to ``rate_per_s`` of full stick per second."""
        if not (math.isfinite(rate_per_s) and rate_per_s >= 0.0):
            raise ValueError(f"slew rate must be finite and >= 0, got {rate_per_s!r}")
        self._rate_per_s[dof] = rate_per_s
        self._step[dof] = rate_per_s * self.full_stick[dof] if rate_per_s > 0.0 else math.inf
        self._active = any(r > 0.0 for r in self._rate_per_s)

    def reset(self) -> None:
        """The command went neutral: the shaped demand is zero from now on, at once."""
        self._out = [0.0] * 6
        self._last_s = None

    def shape(self, demand: list[float], now_s: float) -> list[float]:
        """The demand to allocate at ``now_s`` (monotonic s) for the pilot's ``demand``.

        Returns ``demand`` itself when nothing is limited (and remembers it, so that a limit set
        in flight starts from the demand in force); a new list otherwise.
        """
        last_s, self._last_s = self._last_s, now_s
        if not self._active:
            self._out = demand
            return demand
        dt_s = 0.0 if last_s is None else min(max(now_s - last_s, 0.0), MAX_STEP_S)
        out = self._out
        shaped = [0.0] * 6
        for i in range(6):
            target, held, limit = demand[i], out[i], self._step[i]
            step = limit * dt_s
            if limit == math.inf:
                shaped[i] = target
            elif target > held + step:
                shaped[i] = held + step
            elif target < held - step:
                shaped[i] = held - step
            else:
                shaped[i] = target
        self._out = shaped
        return shaped
