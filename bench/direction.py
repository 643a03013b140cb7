"""End-to-end-equivalent direction error: random sticks → the daemon's mapping and allocator →
the PWM it sends → thrust from the T200 table → the wrench the vehicle gets.

Run: `make bench` (or `.venv/bin/python bench/direction.py [--sticks N] [--seed S]`). Prints a
table and writes bench/results/direction.json. Not a test.

* Sticks: N seeded MANUAL_CONTROL sets (x, y, r uniform in -1000..1000, z in ArduSub's 0..1000),
  each axis at neutral with probability 1/4 (pilots often fly one or two axes).
* The daemon: the PilotMapper and Allocator built from config/daemon.yaml's defaults
  (``service.daemon.allocation_setup``: what `rovalloc run` builds) at full pilot gain (a gain
  button pressed up to JS_GAIN_MAX), then the integer PWM it sends.
* Decoded like the vehicle does it: thrust from the T200 table at the vehicle's voltage for
  each PWM (zero band and µs rounding included), wrench = B · thrust.
* Angle between the achieved and the demanded wrench in a space where every controlled DOF is
  divided by the vehicle's attainable maximum along it (the larger of its two signs, an LP
  over all thrusters); pitch M, which no thruster of the standard frame controls, is left out.
  Only demands above 5 % of the attainable magnitude along their direction count (the LP's
  largest scale of the demand is below 20): below it the PWM's resolution is the direction.
* Scale ÷ optimum: the achieved wrench projected on the demand, over min(1, LP scale).
* Baseline: ArduSub's VECTORED mix with each motor clipped to ±1 (bench/ardusub_mix.py) fed the
  same shaped sticks (the daemon's demand over its full-stick wrench). Its full stick is full
  motor output, more than the daemon's full-stick wrench along some axes, so its scale over
  the optimum can exceed 1 where it does not saturate; its direction error is the point.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from allocator import Allocator, DirectionPolicy, Vehicle  # noqa: E402
from bench.ardusub_mix import ardusub_baseline  # noqa: E402
from service.daemon.allocation_setup import DaemonAllocation, daemon_allocation  # noqa: E402
from service.params.table import build_allocator  # noqa: E402

GOAL_P95_DEG = 1.0
GOAL_MAX_DEG = 3.0
MIN_DEMAND = 0.05  # of the attainable magnitude along the demand's direction


def random_sticks(count: int, seed: int) -> np.ndarray:
    """(count, 4) MANUAL_CONTROL x, y, z, r; z in ArduSub's 0..1000 (500 neutral)."""
    rng = np.random.default_rng(seed)
    sticks = np.column_stack([rng.integers(-1000, 1001, count), rng.integers(-1000, 1001, count),
                              rng.integers(0, 1001, count), rng.integers(-1000, 1001, count)])
    neutral = np.array([0, 0, 500, 0])
    idle = rng.random((count, 4)) < 0.25
    sticks[idle] = np.broadcast_to(neutral, sticks.shape)[idle]
    return sticks


def lp_limit(b_c: np.ndarray, tau_c: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Largest s >= 0 (no upper bound) with B_c f = s·tau_c, lo <= f <= hi (HiGHS)."""
    n = b_c.shape[1]
    res = linprog(np.r_[np.zeros(n), -1.0], A_eq=np.hstack([b_c, -tau_c[:, None]]),
                  b_eq=np.zeros(len(tau_c)), bounds=[*zip(lo, hi, strict=True), (0.0, None)],
                  method="highs")
    assert res.status == 0, res.message
    return float(res.x[-1])


def decoded_wrench(vehicle: Vehicle, pwm_us: np.ndarray) -> np.ndarray:
    """The wrench the vehicle gets for the PWM sent: T200 table at the vehicle's voltage."""
    thrust = vehicle.curve_table.thrust_from_pwm(np.asarray(pwm_us, dtype=float),
                                                 vehicle.supply_voltage_v)
    reversed_ = np.array([t.reversed for t in vehicle.thrusters])
    return np.asarray(vehicle.B @ np.where(reversed_, -thrust, thrust))


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    cos = float(a @ b) / max(float(np.linalg.norm(a) * np.linalg.norm(b)), 1e-300)
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def _stats(values: list[float]) -> dict[str, float]:
    v = np.asarray(values)
    return {"mean": float(v.mean()), "p95": float(np.percentile(v, 95)), "max": float(v.max())}


def measure(daemon: DaemonAllocation, sticks: np.ndarray) -> dict[str, object]:
    vehicle = daemon.vehicle
    per = build_allocator(vehicle, dataclasses.replace(
        daemon.spec, direction_policy=DirectionPolicy.PER_SUBSYSTEM))
    allocators: dict[str, Allocator] = {
        f"daemon ({daemon.spec.direction_policy.value})": daemon.allocator}
    if daemon.spec.direction_policy is not DirectionPolicy.PER_SUBSYSTEM:
        allocators["daemon with ALLOC_DIR 0 (per_subsystem)"] = per
    rows = sorted(i for sub in vehicle.subsystems for i in sub.dofs)
    b_c = vehicle.B[rows]
    lo, hi = daemon.allocator.f_min_n, daemon.allocator.f_max_n
    eye = np.eye(len(rows))
    axis_max = np.array([max(lp_limit(b_c, e, lo, hi), lp_limit(b_c, -e, lo, hi)) for e in eye])
    full_stick = np.asarray(daemon.config.pilot.full_stick)
    angles: dict[str, list[float]] = {k: [] for k in [*allocators, "ArduSub-style mix + clip"]}
    ratios: dict[str, list[float]] = {k: [] for k in angles}
    worst: dict[str, tuple[float, list[int]]] = {k: (-1.0, []) for k in angles}
    counted = 0
    for x, y, z, r in sticks.tolist():
        tau = np.array(daemon.pilot.wrench_values(x, y, z, r))
        want = tau[rows] / axis_max
        if not np.any(want):
            continue
        limit = lp_limit(b_c, tau[rows], lo, hi)
        if limit > 1.0 / MIN_DEMAND:
            continue
        counted += 1
        got = {name: decoded_wrench(vehicle, alloc.allocate(tau).pwm_us)
               for name, alloc in allocators.items()}
        got["ArduSub-style mix + clip"] = ardusub_baseline(vehicle, daemon.allocator, tau,
                                                           full_stick)
        for name, wrench in got.items():
            g = wrench[rows] / axis_max
            angle = _angle_deg(g, want)
            angles[name].append(angle)
            ratios[name].append(float(g @ want / (want @ want)) / min(1.0, limit))
            if angle > worst[name][0]:
                worst[name] = (angle, [x, y, z, r])
    out: dict[str, object] = {
        "sticks": len(sticks), "counted": counted,
        "options": daemon.describe().replace(f"{ROOT}/", ""),
        "axis_max": dict(zip([("X", "Y", "Z", "K", "M", "N")[i] for i in rows],
                             axis_max.tolist(), strict=True))}
    for name in angles:
        out[name] = {"direction_error_deg": _stats(angles[name]),
                     "scale_over_optimum": {"mean": float(np.mean(ratios[name])),
                                            "worst": float(np.min(ratios[name]))},
                     "worst_sticks": worst[name][1]}
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sticks", type=int, default=600)
    parser.add_argument("--seed", type=int, default=12)
    parser.add_argument("--config", default=str(ROOT / "config" / "daemon.yaml"),
                        help="daemon YAML whose allocation is measured")
    args = parser.parse_args()
    daemon = daemon_allocation(args.config, defaults_only=True)
    # full pilot gain (JS_GAIN_DEFAULT 1): the whole stick authority, saturation included
    daemon.pilot.set_gain_limits(dataclasses.replace(daemon.pilot.gain.limits, default=1.0))
    results = measure(daemon, random_sticks(args.sticks, args.seed))
    print(results["options"])
    print(f"{args.sticks} seeded stick sets, {results['counted']} above {MIN_DEMAND:.0%} of the "
          "attainable magnitude; PWM decoded with the T200 table at "
          f"{daemon.vehicle.supply_voltage_v:g} V")
    print(f"{'':<42}{'direction error mean / p95 / max':>34}{'scale / optimum mean / worst':>31}")
    goal_met = None
    for name, entry in results.items():
        if not isinstance(entry, dict) or "direction_error_deg" not in entry:
            continue
        d, s = entry["direction_error_deg"], entry["scale_over_optimum"]
        print(f"{name:<42}{d['mean']:>15.2f}° {d['p95']:>6.2f}° {d['max']:>7.2f}°"
              f"{s['mean']:>22.3f} / {s['worst']:.3f}")
        if goal_met is None:  # the first row is the daemon's default
            goal_met = d["p95"] <= GOAL_P95_DEG and d["max"] <= GOAL_MAX_DEG
            entry["goal"] = {"p95_deg": GOAL_P95_DEG, "max_deg": GOAL_MAX_DEG, "met": goal_met}
    print(f"goal p95 <= {GOAL_P95_DEG:g}°, max <= {GOAL_MAX_DEG:g}° (default policy): "
          f"{'met' if goal_met else 'NOT met'}")
    out = ROOT / "bench" / "results" / "direction.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
