"""The assist manoeuvres a plant is flown through, each giving its figures.

Each manoeuvre takes a fresh :class:`~tests.assist.assist_loop.ClosedLoop` (any plant, any
sensors, any pilot gain), engages its mode 0.2 s in, lets the loops settle, flies the sticks
and returns ``{figure: value}`` (SI units: m, s, m/s, degrees for angles) plus ``left_mode``
(1.0 when the assists were no longer in the mode engaged at the end: a stale drop or a trip).
``time_scale`` shortens every phase alike, for smoke tests. The targets are those of
docs/assist.md §4 where it gives one (the descent's ideal: the default gains' full-stick rate);
they are shown by ``bench/assist_family.py``, not asserted.

Depth is the simulator's true depth; the reference of a hold is the depth at the end of the
settling, so a steady offset of the captured target is not counted as an error.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from service.assist import AssistGains, AssistMode, ModeChange
from tests.assist.assist_loop import ClosedLoop, heading_unwrapped, step_metrics

__all__ = ["FIGURES", "MANOEUVRES", "STICKS_CENTRED", "Figure", "Manoeuvre", "fly_all"]

SETTLE_S = 5.0  # after engaging: the depth integrator takes up a ±10 N load
STABILIZE_SETTLE_S = 2.0
FULL = 1000  # a full stick, MANUAL_CONTROL units
STEP_M = 0.5  # the commanded depth step (down)
BAND_M = 0.02  # settled: within ±2 cm of the target
BUOYANCY_STEP_N = 10.0

Figures = dict[str, float]
Manoeuvre = Callable[[ClosedLoop, float], Figures]


@dataclass(frozen=True)
class Figure:
    """One figure of the family table: the manoeuvre giving it, its unit for display, the value
    it ideally has and the target docs/assist.md §4 gives (None: no target); its badness is
    |value - ideal|."""

    name: str
    label: str
    manoeuvre: str
    unit: str  # "cm", "s", "m/s", "deg": display only, values are SI (m, s, m/s) or degrees
    target: float | None = None  # in the value's own units
    ideal: float = 0.0

    def badness(self, value: float) -> float:
        """How far the value is from ideal (nan stays nan: the table shows it)."""
        return abs(value - self.ideal)

    def beyond(self, value: float) -> bool:
        """Whether ``value`` misses the target (nan misses it; no target: never)."""
        return self.target is not None and not self.badness(value) <= self.target


FIGURES: tuple[Figure, ...] = (
    Figure("hold_p2p_m", "hold p2p", "hold_centred", "cm", 0.02),
    Figure("forward_err_m", "fwd err", "full_forward", "cm", 0.03),
    Figure("forward_yaw_err_m", "fwd+yaw err", "full_forward_and_yaw", "cm", 0.05),
    Figure("buoyancy_step_err_m", "±10N err", "buoyancy_step", "cm"),
    Figure("step_settle_s", "step settle", "commanded_step", "s", 5.0),
    Figure("step_steady_err_m", "step steady", "commanded_step", "cm", 0.02),
    Figure("step_overshoot_m", "step over", "commanded_step", "cm", 0.10),
    # ideally the full-stick rate the default gains command
    Figure("descent_rate_m_s", "descent", "full_descent", "m/s", None,
           AssistGains().descent_rate_max_m_s),
    Figure("surge_sway_roll_deg", "roll", "surge_and_sway", "deg", 2.0),
    Figure("surge_sway_pitch_deg", "pitch", "surge_and_sway", "deg", 2.0),
    Figure("surge_sway_heading_drift_deg", "hdg drift", "surge_and_sway", "deg", 1.0),
    Figure("yaw_past_release_deg", "yaw past", "yaw_release", "deg", 5.0),
    # the same surge and sway after full_forward in DEPTH HOLD: what the assists learned
    # of the horizontals' arm there (service.assist.coupling) in use
    Figure("learned_tilt_deg", "tilt learned", "surge_sway_after_forward", "deg", 2.0),
)


def _engage(loop: ClosedLoop, mode: AssistMode, settle_s: float) -> None:
    loop.run(0.2)  # the first samples reach the estimate
    change = loop.request(mode)
    if change is ModeChange.REFUSED:
        raise RuntimeError(f"{mode.name} refused on a level vehicle at rest")
    loop.run(settle_s)


def _left(loop: ClosedLoop, mode: AssistMode) -> float:
    return 0.0 if loop.trace.outputs[-1].mode is mode else 1.0


def _depth(loop: ClosedLoop, span: slice) -> np.ndarray:
    return loop.trace.array("depth_m")[span]


def hold_centred(loop: ClosedLoop, time_scale: float = 1.0) -> Figures:
    """DEPTH HOLD, sticks centred for 12 s: depth peak to peak (a limit cycle, a thrash)."""
    _engage(loop, AssistMode.DEPTH_HOLD, SETTLE_S * time_scale)
    depth = _depth(loop, loop.run(12.0 * time_scale))
    return {"hold_p2p_m": float(depth.max() - depth.min()),
            "left_mode": _left(loop, AssistMode.DEPTH_HOLD)}


def _held_under(loop: ClosedLoop, time_scale: float, name: str, **sticks: int) -> Figures:
    _engage(loop, AssistMode.DEPTH_HOLD, SETTLE_S * time_scale)
    reference = loop.trace.depth_m[-1]
    depth = _depth(loop, loop.run(10.0 * time_scale, **sticks))
    return {name: float(np.abs(depth - reference).max()),
            "left_mode": _left(loop, AssistMode.DEPTH_HOLD)}


def full_forward(loop: ClosedLoop, time_scale: float = 1.0) -> Figures:
    """DEPTH HOLD, full forward for 10 s: the largest depth error."""
    return _held_under(loop, time_scale, "forward_err_m", x=FULL)


def full_forward_and_yaw(loop: ClosedLoop, time_scale: float = 1.0) -> Figures:
    """DEPTH HOLD, full forward and full yaw for 10 s: the largest depth error."""
    return _held_under(loop, time_scale, "forward_yaw_err_m", x=FULL, r=FULL)


def buoyancy_step(loop: ClosedLoop, time_scale: float = 1.0) -> Figures:
    """DEPTH HOLD, 10 N more buoyancy for 6 s, then 10 N less for 6 s: the largest error."""
    _engage(loop, AssistMode.DEPTH_HOLD, SETTLE_S * time_scale)
    reference = loop.trace.depth_m[-1]
    loop.sim.set_external_force_ned(0.0, 0.0, -BUOYANCY_STEP_N)  # NED: up
    up = _depth(loop, loop.run(6.0 * time_scale))
    loop.sim.set_external_force_ned(0.0, 0.0, BUOYANCY_STEP_N)
    down = _depth(loop, loop.run(6.0 * time_scale))
    loop.sim.set_external_force_ned(0.0, 0.0, 0.0)
    return {"buoyancy_step_err_m": float(np.abs(np.concatenate([up, down]) - reference).max()),
            "left_mode": _left(loop, AssistMode.DEPTH_HOLD)}


def commanded_step(loop: ClosedLoop, time_scale: float = 1.0) -> Figures:
    """DEPTH HOLD, a commanded target 0.5 m deeper: time to settle within ±2 cm (inf: not
    within it at the end of the 10 s), steady error (mean over the last second), overshoot."""
    _engage(loop, AssistMode.DEPTH_HOLD, SETTLE_S * time_scale)
    t0_s, start = loop.sim.time_s, loop.trace.depth_m[-1]
    target = start + STEP_M
    loop.assist.set_depth_target(target, loop.estimate.snapshot(t0_s))
    span = loop.run(10.0 * time_scale)
    time_s, depth = loop.trace.array("time_s")[span], _depth(loop, span)
    m = step_metrics(time_s, depth, start, target, t0_s, BAND_M)
    settled = abs(depth[-1] - target) <= BAND_M
    return {"step_settle_s": m.settle_s if settled else math.inf,
            "step_steady_err_m": m.steady_error_m, "step_overshoot_m": m.overshoot_m,
            "left_mode": _left(loop, AssistMode.DEPTH_HOLD)}


def full_descent(loop: ClosedLoop, time_scale: float = 1.0) -> Figures:
    """DEPTH HOLD, full down stick for 6 s: the mean descent rate over the last half."""
    _engage(loop, AssistMode.DEPTH_HOLD, SETTLE_S * time_scale)
    span = loop.run(6.0 * time_scale, z=0)
    time_s, depth = loop.trace.array("time_s")[span], _depth(loop, span)
    half = time_s.size // 2
    rate = (depth[-1] - depth[half]) / (time_s[-1] - time_s[half])
    return {"descent_rate_m_s": float(rate), "left_mode": _left(loop, AssistMode.DEPTH_HOLD)}


def surge_and_sway(loop: ClosedLoop, time_scale: float = 1.0) -> Figures:
    """STABILIZE, full forward and full sway for 13 s: the largest roll and pitch, and how far
    the heading drifts from where it was held."""
    _engage(loop, AssistMode.STABILIZE, STABILIZE_SETTLE_S * time_scale)
    start = heading_unwrapped(loop.trace)[-1]
    span = loop.run(13.0 * time_scale, x=FULL, y=FULL)
    tr = loop.trace
    return {
        "surge_sway_roll_deg": math.degrees(float(np.abs(tr.array("roll_rad")[span]).max())),
        "surge_sway_pitch_deg": math.degrees(float(np.abs(tr.array("pitch_rad")[span]).max())),
        "surge_sway_heading_drift_deg": math.degrees(
            float(np.abs(heading_unwrapped(tr)[span] - start).max())),
        "left_mode": _left(loop, AssistMode.STABILIZE)}


def yaw_release(loop: ClosedLoop, time_scale: float = 1.0) -> Figures:
    """STABILIZE, full yaw stick for 2 s, then centred for 5 s: how far it turns past the
    heading at the release."""
    _engage(loop, AssistMode.STABILIZE, STABILIZE_SETTLE_S * time_scale)
    loop.run(2.0 * time_scale, r=FULL)
    released = heading_unwrapped(loop.trace)[-1]
    span = loop.run(5.0 * time_scale)
    after = heading_unwrapped(loop.trace)[span]
    return {"yaw_past_release_deg": math.degrees(float(np.abs(after - released).max())),
            "left_mode": _left(loop, AssistMode.STABILIZE)}


def surge_sway_after_forward(loop: ClosedLoop, time_scale: float = 1.0) -> Figures:
    """Full forward in DEPTH HOLD, then full surge and sway in STABILIZE: the largest roll (and
    pitch, where a thruster pitches the vehicle: not the standard frame's hull) of the second,
    with what the first taught the assists."""
    full_forward(loop, time_scale)
    figures = surge_and_sway(loop, time_scale)
    pitch_levelled = loop.owners[4] is not None
    return {"learned_tilt_deg": max(figures["surge_sway_roll_deg"],
                                    figures["surge_sway_pitch_deg"] if pitch_levelled else 0.0),
            "left_mode": figures["left_mode"]}


MANOEUVRES: dict[str, Manoeuvre] = {
    "hold_centred": hold_centred,
    "full_forward": full_forward,
    "full_forward_and_yaw": full_forward_and_yaw,
    "buoyancy_step": buoyancy_step,
    "commanded_step": commanded_step,
    "full_descent": full_descent,
    "surge_and_sway": surge_and_sway,
    "yaw_release": yaw_release,
    "surge_sway_after_forward": surge_sway_after_forward,
}

#: Manoeuvres with the sticks centred throughout: the pilot's wrench is zero whatever the pilot
#: gain, so the gain does not reach them (one flight serves every gain).
STICKS_CENTRED = frozenset({"hold_centred", "buoyancy_step", "commanded_step"})


def fly_all(make_loop: Callable[[], ClosedLoop], time_scale: float = 1.0
            ) -> dict[str, Figures]:
    """Every manoeuvre, each on a fresh loop from ``make_loop``: {manoeuvre: figures}."""
    return {name: fly(make_loop(), time_scale) for name, fly in MANOEUVRES.items()}
