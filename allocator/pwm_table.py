"""Thrust → PWM for each thruster of one allocator, precomputed as piecewise-linear segments.

The inverse thrust curve at the supply voltage (``CurveAtVoltage``'s forward and reverse tables)
is laid out per thruster and per sign of thrust along ``d_b`` (a reversed thruster swaps the two
branches), as segment starts, slopes and intercepts. One lookup is then a ``bisect`` and one
multiply-add on plain floats, the same arithmetic as ``np.interp`` on the branch tables.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence

from allocator.thruster_curve import ZERO_THRUST_N, CurveAtVoltage

__all__ = ["PwmTable"]

# (segment starts, (slope, origin, intercept) per segment) of one branch; segment j covers
# [starts[j], starts[j + 1]) and gives slope · (|f| - origin) + intercept.
_Segments = tuple[tuple[float, ...], tuple[tuple[float, float, float], ...]]


def _segments(fs: Sequence[float], ps: Sequence[float], band_n: float,
              neutral_us: float) -> _Segments:
    """Segments over thrust magnitudes > 0, with flat ends: below the first measured thrust
    the nearer of neutral (under ``band_n``) and the zero band's edge (its PWM), above the last
    the curve is clamped (its PWM)."""
    starts = (0.0, band_n, *fs)
    slopes = [0.0, 0.0] + [(ps[j] - ps[j - 1]) / (fs[j] - fs[j - 1])
                           for j in range(1, len(fs))] + [0.0]
    intercepts = [neutral_us, ps[0], *ps]
    return starts, tuple(zip(slopes, starts, intercepts, strict=True))


class PwmTable:
    """Per-thruster thrust (N, along ``d_b``) → PWM (µs, integer, clamped to the PWM range)."""

    def __init__(self, curve: CurveAtVoltage, reversed_: Sequence[bool], pwm_min_us: float,
                 pwm_neutral_us: int, pwm_max_us: float) -> None:
        fwd = _segments(curve.fwd_f, curve.fwd_p, curve.fwd_band_n, float(pwm_neutral_us))
        rev = _segments(curve.rev_f, curve.rev_p, curve.rev_band_n, float(pwm_neutral_us))
        self.curve = curve
        self.neutral_us = int(pwm_neutral_us)
        self.pwm_min_us = float(pwm_min_us)
        self.pwm_max_us = float(pwm_max_us)
        #: (positive-thrust branch, negative-thrust branch) per thruster.
        self.branches: tuple[tuple[_Segments, _Segments], ...] = tuple(
            (rev, fwd) if r else (fwd, rev) for r in reversed_)
        self._reversed = tuple(bool(r) for r in reversed_)
        #: Interpolation stays between table PWMs; when they all lie inside the PWM range the
        #: clamp cannot change the rounded result and is skipped.
        table_p = (*curve.fwd_p, *curve.rev_p)
        self.clamps = min(table_p) < self.pwm_min_us or max(table_p) > self.pwm_max_us

    def pwm_list(self, thrust_n: Sequence[float]) -> list[int]:
        """PWM per thruster for one thrust vector (plain floats in, ints out)."""
        zero = ZERO_THRUST_N
        neutral = self.neutral_us
        right = bisect.bisect_right
        out: list[int] = []
        if self.clamps:
            lo, hi = self.pwm_min_us, self.pwm_max_us
            for x, (pos, neg) in zip(thrust_n, self.branches, strict=True):
                if x > zero:
                    k, s, c = pos[1][right(pos[0], x) - 1]
                    p = k * (x - s) + c
                elif x < -zero:
                    x = -x
                    k, s, c = neg[1][right(neg[0], x) - 1]
                    p = k * (x - s) + c
                else:
                    out.append(neutral)
                    continue
                out.append(round(lo if p < lo else hi if p > hi else p))
            return out
        for x, (pos, neg) in zip(thrust_n, self.branches, strict=True):
            if x > zero:
                k, s, c = pos[1][right(pos[0], x) - 1]
                out.append(round(k * (x - s) + c))
            elif x < -zero:
                x = -x
                k, s, c = neg[1][right(neg[0], x) - 1]
                out.append(round(k * (x - s) + c))
            else:
                out.append(neutral)
        return out
