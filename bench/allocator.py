"""Allocator benchmark: per-call cost of each mode, a 20,000-wrench batch, linprog, and quality.

Run: `make bench` (or `.venv/bin/python bench/allocator.py [--batch N] [--linprog N]`). Prints a
table and writes bench/results/allocator.json. Not a test: the numbers depend on the machine.

Columns: `us/call loop` is the full `allocate()` (wrench check, both stages, PWM, the Allocation)
in a loop over 2,000 wrenches, the median of `--repeat` best-of-3 runs (the machine is shared);
`+all fields` also reads every field of each result once (arrays are built on first access);
`us/wrench batch` is one `allocate_batch()` over N wrenches (each row through `allocate()`, the
results stacked into arrays), divided by N.

Quality is measured against the exact optimum (the largest scale along the demand's direction
inside the attainable set, checked against linprog here) for Garus, exact and an ArduSub-style
baseline: the VECTORED mixer's factors (ArduPilot AP_Motors6DOF.cpp, as tabulated in
bluerov2-t200.md §2.1), each motor clipped to ±1, PWM = 1500 + 400·motor, thrust from the T200
curve.
"""

from __future__ import annotations

import argparse
import itertools
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from allocator import Allocator, Distribution, Feasibility, Vehicle, load_vehicle  # noqa: E402
from allocator.feasibility import ZonotopeFacets  # noqa: E402

# the ArduSub-style clipped mix lives in bench/ardusub_mix.py (the e2e tests use it too)
from bench.ardusub_mix import ardusub_baseline  # noqa: E402

ALLOCATION_FIELDS = ("thrust_n", "pwm_us", "command_norm", "tau_demanded", "tau_feasible",
                     "tau_achieved", "tau_unallocated", "scale", "subsystem_scales", "feasible",
                     "saturated_upper", "saturated_lower", "bounded_back")


def wrenches(vehicle: Vehicle, count: int, seed: int = 1) -> np.ndarray:
    """Random directions over the controlled DOFs, sized up to 1.5× the per-axis maximum."""
    rng = np.random.default_rng(seed)
    alloc = Allocator(vehicle)
    axis_max = np.zeros(6)
    for k, sub in enumerate(vehicle.subsystems):
        members = list(sub.thrusters)
        facets = ZonotopeFacets.build(vehicle.subsystem_matrix(k), alloc.f_min_n[members],
                                      alloc.f_max_n[members])
        axis_max[list(sub.dofs)] = facets.limit_batch(np.eye(len(sub.dofs)))
    d = rng.normal(size=(count, 6))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * axis_max * rng.uniform(0, 1.5, size=(count, 1))


def time_calls(alloc: Allocator, taus: list[list[float]], reps: int = 3,
               read_all: bool = False) -> float:
    """Best-of-reps µs per allocate() call over the given wrenches (``read_all``: and every
    field of each result read once, which builds the arrays that are built lazily)."""
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        if read_all:
            for tau in taus:
                r = alloc.allocate(tau)
                for field in ALLOCATION_FIELDS:
                    getattr(r, field)
        else:
            for tau in taus:
                alloc.allocate(tau)
        best = min(best, (time.perf_counter() - t0) / len(taus) * 1e6)
    return best


def linprog_scales(vehicle: Vehicle, alloc: Allocator, tau: np.ndarray) -> list[float]:
    out = []
    for k, sub in enumerate(vehicle.subsystems):
        t_mat, members = vehicle.subsystem_matrix(k), list(sub.thrusters)
        demand = tau[list(sub.dofs)]
        if not np.any(demand):
            out.append(1.0)
            continue
        n = len(members)
        res = linprog(np.r_[np.zeros(n), -1.0], A_eq=np.hstack([t_mat, -demand[:, None]]),
                      b_eq=np.zeros(len(demand)),
                      bounds=[*zip(alloc.f_min_n[members], alloc.f_max_n[members], strict=True),
                              (0.0, 1.0)], method="highs")
        out.append(float(res.x[-1]))
    return out


def quality(vehicle: Vehicle, taus: np.ndarray, with_ardusub: bool) -> dict[str, dict[str, float]]:
    exact = Allocator(vehicle, Feasibility.EXACT)
    garus = Allocator(vehicle, Feasibility.GARUS, Distribution.PSEUDO_INVERSE)
    dofs = sorted({i for s in vehicle.subsystems for i in s.dofs})
    axis_max = np.zeros(6)
    for k, sub in enumerate(vehicle.subsystems):
        members = list(sub.thrusters)
        axis_max[list(sub.dofs)] = ZonotopeFacets.build(
            vehicle.subsystem_matrix(k), exact.f_min_n[members],
            exact.f_max_n[members]).limit_batch(np.eye(len(sub.dofs)))
    rel: dict[str, list[float]] = {"garus": [], "exact": [], "ardusub": []}
    angles: list[float] = []
    for tau in taus:
        best = exact.allocate(tau).scale
        if best <= 0:
            continue
        rel["exact"].append(exact.allocate(tau).scale / best)
        rel["garus"].append(garus.allocate(tau).scale / best)
        if with_ardusub:
            got, want = ardusub_baseline(vehicle, exact, tau, axis_max)[dofs], tau[dofs]
            s = float(got @ want / (want @ want))
            rel["ardusub"].append(min(s, 1.0) / best)
            cos = got @ want / max(np.linalg.norm(got) * np.linalg.norm(want), 1e-300)
            angles.append(float(np.degrees(np.arccos(np.clip(cos, -1, 1)))))
    out = {k: {"mean": float(np.mean(v)), "min": float(np.min(v))} for k, v in rel.items() if v}
    if angles:
        out["ardusub"]["direction_error_mean_deg"] = float(np.mean(angles))
        out["ardusub"]["direction_error_p95_deg"] = float(np.percentile(angles, 95))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=20_000)
    parser.add_argument("--linprog", type=int, default=2_000)
    parser.add_argument("--single", type=int, default=2_000)
    parser.add_argument("--repeat", type=int, default=5, help="runs of the per-call loop (median)")
    args = parser.parse_args()
    results: dict[str, object] = {"python": platform.python_version(),
                                  "machine": platform.machine(), "batch": args.batch,
                                  "linprog_subsample": args.linprog, "vehicles": {}}
    print(f"{'vehicle':<15}{'mode':<22}{'us/call loop':>13}{'+all fields':>12}"
          f"{'us/wrench batch':>16}  (batch of N)")
    for name in ("bluerov2", "bluerov2_heavy"):
        vehicle = load_vehicle(ROOT / "config" / f"{name}.yaml")
        taus = wrenches(vehicle, args.batch)
        tau_lists = taus.tolist()
        entry: dict[str, object] = {"modes": {}}
        combos = [(f, d, False) for f, d in itertools.product(Feasibility, Distribution)]
        combos.append((Feasibility.EXACT, Distribution.MIN_NORM, True))
        for feas, dist, comp in combos:
            alloc = Allocator(vehicle, feas, dist, compensate_coupling=comp)
            some = tau_lists[: args.single]
            # Median of several best-of-3 runs: the machine is shared, single runs jump.
            single = statistics.median(time_calls(alloc, some) for _ in range(args.repeat))
            full = statistics.median(time_calls(alloc, some, read_all=True) for _ in range(3))
            # The heavy frame's general min-norm path is the slowest: a tenth of the batch.
            rows = taus if name == "bluerov2" or dist is Distribution.PSEUDO_INVERSE \
                else taus[: args.batch // 10]
            t0 = time.perf_counter()
            alloc.allocate_batch(rows)
            batch = (time.perf_counter() - t0) / len(rows) * 1e6
            key = f"{feas.value}+{dist.value}" + ("+coupling" if comp else "")
            entry["modes"][key] = {  # type: ignore[index]
                "us_per_call": single, "us_per_call_reading_all_fields": full,
                "us_per_wrench_batch": batch, "batch_rows": len(rows)}
            print(f"{name:<15}{key:<22}{single:>13.1f}{full:>12.1f}{batch:>16.2f}  ({len(rows)})")
        exact = Allocator(vehicle, Feasibility.EXACT, Distribution.MIN_NORM)
        sub = taus[: args.linprog]
        t0 = time.perf_counter()
        lp = [min(linprog_scales(vehicle, exact, t)) for t in sub]
        lp_us = (time.perf_counter() - t0) / len(sub) * 1e6
        ours = [exact.allocate(t).scale for t in sub]
        diff = max(abs(a - b) / max(b, 1e-12) for a, b in zip(ours, lp, strict=True))
        exact_us = entry["modes"]["exact+min_norm"]["us_per_call"]  # type: ignore[index]
        entry["linprog"] = {"us_per_wrench": lp_us, "max_rel_scale_diff": diff,
                            "speedup_exact_min_norm": lp_us / exact_us}
        print(f"{name:<15}{'linprog (HiGHS)':<22}{lp_us:>13.1f}   max rel diff {diff:.1e}, "
              f"exact+min_norm is {lp_us / exact_us:.0f}x faster")
        q = quality(vehicle, taus[:5000], with_ardusub=name == "bluerov2")
        entry["quality_vs_exact_optimum"] = q
        for mode, vals in q.items():
            extra = "".join(f", {k} {v:.2f}" for k, v in vals.items() if k.startswith("dir"))
            print(f"{name:<15}{'quality ' + mode:<22} mean {vals['mean']:.4f} "
                  f"min {vals['min']:.4f}{extra}")
        solvers = Allocator(vehicle).subsystem_solvers
        stage = [statistics.median(
            _time_solve(s, [t[list(sub_.dofs)].tolist() for t in taus[:2000]]) for _ in range(3))
            for s, sub_ in zip(solvers, vehicle.subsystems, strict=True)]
        entry["exact_min_norm_stage_us_per_subsystem"] = stage
        print(f"{name:<15}{'stages only':<22} " + ", ".join(f"{v:.1f} us" for v in stage))
        if name == "bluerov2":
            modes = entry["modes"]
            targets = {  # the targets this product set itself for the standard frame
                "exact+min_norm <= 20 us": modes["exact+min_norm"]["us_per_call"] <= 20.0,  # type: ignore[index]
                "exact+min_norm >= 50x linprog": lp_us / exact_us >= 50.0,
                "garus+pinv <= 10 us": modes["garus+pinv"]["us_per_call"] <= 10.0,  # type: ignore[index]
            }
            entry["targets_met"] = targets
            print(f"{name:<15}{'targets':<22} " + ", ".join(
                f"{k}: {'yes' if v else 'NO'}" for k, v in targets.items()))
        results["vehicles"][name] = entry  # type: ignore[index]
    out = ROOT / "bench" / "results" / "allocator.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {out.relative_to(ROOT)}")
    return 0


def _time_solve(solver: object, taus: list[list[float]]) -> float:
    solve = solver.solve  # type: ignore[attr-defined]
    t0 = time.perf_counter()
    for t in taus:
        solve(t)
    return (time.perf_counter() - t0) / len(taus) * 1e6


if __name__ == "__main__":
    sys.exit(main())
