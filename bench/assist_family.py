"""The pilot assists flown on the plant family: the worst figure of each target, per case.

Run: `.venv/bin/python bench/assist_family.py [--jobs N] [--case NAME ...] [--pilot-gain G ...]
[--quick]` (about 2 minutes on 2 cores). Every member of tests/assist/plant_family.py (the
buoyant BlueROV2 varied in mass, inertia, thrust, damping, buoyancy and sensing, ArduPilot
SITL's submarine, the corners) flies every manoeuvre of tests/assist/manoeuvres.py at pilot gains
0.5 (ArduSub's default) and 1.0, with the allocator and the assists built for
config/bluerov2.yaml. A manoeuvre with the sticks centred flies once: the gain does not reach
it. Prints the worst figure per target across the family (and the case it came from), then
every case; writes bench/results/assist_family.json (unless --case or --quick narrow the run).
Not a test: the figures are what the current gains give; `!` marks a figure beyond the target
docs/assist.md §4 gives, `M` a manoeuvre that ended out of the mode it engaged.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from service.assist import AssistGains  # noqa: E402
from tests.assist.manoeuvres import FIGURES, MANOEUVRES, STICKS_CENTRED, Figure  # noqa: E402
from tests.assist.plant_family import FAMILY, case_named  # noqa: E402

RESULTS = ROOT / "bench" / "results" / "assist_family.json"
PILOT_GAINS = (0.5, 1.0)
_SCALE = {"cm": 100.0, "s": 1.0, "m/s": 1.0, "deg": 1.0}  # SI value -> display unit

Task = tuple[str, float, str]  # case, pilot gain, manoeuvre
Figures = dict[str, float]


def fly(task: Task, time_scale: float) -> tuple[Task, Figures, float]:
    """One manoeuvre of one case at one pilot gain (in a worker process)."""
    case, gain, manoeuvre = task
    start = time.perf_counter()
    figures = MANOEUVRES[manoeuvre](case_named(case).loop(pilot_gain=gain), time_scale)
    return task, figures, time.perf_counter() - start


def _tasks(cases: Sequence[str], gains: Sequence[float]) -> list[Task]:
    tasks = [(c, g, m) for c in cases for g in gains for m in MANOEUVRES
             if m not in STICKS_CENTRED or g == gains[-1]]
    # the SITL plant integrates at 400 Hz: its long flights first
    return sorted(tasks, key=lambda t: case_named(t[0]).sim_file is None)


def run(cases: Sequence[str], gains: Sequence[float], jobs: int, time_scale: float
        ) -> tuple[dict[str, dict[float, Figures]], dict[str, dict[float, list[str]]], float]:
    """{case: {gain: figures}}, {case: {gain: manoeuvres that left their mode}}, CPU seconds."""
    results: dict[str, dict[float, Figures]] = {c: {g: {} for g in gains} for c in cases}
    left: dict[str, dict[float, list[str]]] = {c: {g: [] for g in gains} for c in cases}
    cpu_s = 0.0
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        flights = [pool.submit(fly, task, time_scale) for task in _tasks(cases, gains)]
        for flight in flights:
            (case, gain, manoeuvre), figures, seconds = flight.result()
            cpu_s += seconds
            served = gains if manoeuvre in STICKS_CENTRED else (gain,)
            left_mode = figures.pop("left_mode", 0.0) > 0.0
            for g in served:
                results[case][g].update(figures)
                if left_mode:
                    left[case][g].append(manoeuvre)
    return results, left, cpu_s


def _show(figure: Figure, value: float | None) -> str:
    if value is None or math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "never"
    return f"{value * _SCALE[figure.unit]:.2f}" if figure.unit != "cm" else (
        f"{value * _SCALE[figure.unit]:.1f}")


def _target(figure: Figure) -> str:
    if figure.target is None:
        return "-" if figure.ideal == 0.0 else f"({_show(figure, figure.ideal)})"
    return f"{_show(figure, figure.target)}"


def worst(results: dict[str, dict[float, Figures]]) -> dict[str, dict[str, Any]]:
    """Per figure: the worst value across cases and gains, where, and how many are beyond."""
    out: dict[str, dict[str, Any]] = {}
    for figure in FIGURES:
        rows = [(figure.badness(f[figure.name]), f[figure.name], case, gain)
                for case, by_gain in results.items() for gain, f in by_gain.items()
                if figure.name in f]
        if not rows:
            continue
        _, value, case, gain = max(rows, key=lambda r: math.inf if math.isnan(r[0]) else r[0])
        out[figure.name] = {"value": value, "case": case, "pilot_gain": gain,
                            "target": figure.target, "ideal": figure.ideal,
                            "beyond_target": sum(figure.beyond(r[1]) for r in rows),
                            "of": len(rows)}
    return out


def print_tables(results: dict[str, dict[float, Figures]],
                 left: dict[str, dict[float, list[str]]], gains: Sequence[float]) -> None:
    """The worst table, then one row per case and gain."""
    summary = worst(results)
    print(f"{'figure':<28} {'unit':>4} {'target':>7} {'worst':>7}  {'where':<28} beyond")
    for figure in FIGURES:
        w = summary.get(figure.name)
        if w is None:
            continue
        where = f"{w['case']} @ {w['pilot_gain']:g}"
        print(f"{figure.name:<28} {figure.unit:>4} {_target(figure):>7} "
              f"{_show(figure, w['value']):>7}  {where:<28} {w['beyond_target']}/{w['of']}")
    names = [f"{c} @ {g:g}" for c in results for g in gains]
    width = max(len("case @ pilot gain"), *(len(n) for n in names)) + 1
    head = "".join(f"{f.label:>10}  " for f in FIGURES)  # the cells' marks take the 2
    units = "".join(f"{'[' + f.unit + ']':>10}  " for f in FIGURES)
    print()
    print(f"{'case @ pilot gain':<{width}}{head}")
    print(f"{'':<{width}}{units}")
    for case, by_gain in results.items():
        for gain in gains:
            cells = []
            for f in FIGURES:
                value = by_gain[gain].get(f.name)
                mark = ("!" if value is not None and f.beyond(value) else " ") + (
                    "M" if f.manoeuvre in left[case][gain] else " ")
                cells.append(f"{_show(f, value) + mark:>12}")
            print(f"{f'{case} @ {gain:g}':<{width}}{''.join(cells)}")


def _json_value(value: float) -> float | None:
    return value if math.isfinite(value) else None  # null: not settled (inf) or nan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="worker processes (default: the CPU count)")
    parser.add_argument("--case", action="append", help="only this member (repeatable)")
    parser.add_argument("--pilot-gain", type=float, action="append",
                        help=f"pilot gains to fly at (repeatable; default {PILOT_GAINS})")
    parser.add_argument("--quick", action="store_true",
                        help="every phase a quarter as long (a smoke run; not written)")
    args = parser.parse_args()
    cases = args.case or [c.name for c in FAMILY]
    gains = tuple(sorted(args.pilot_gain or PILOT_GAINS))
    time_scale = 0.25 if args.quick else 1.0
    start = time.perf_counter()
    results, left, cpu_s = run([case_named(c).name for c in cases], gains, args.jobs,
                               time_scale)
    wall_s = time.perf_counter() - start
    print_tables(results, left, gains)
    print(f"\n{len(cases)} cases x {len(gains)} pilot gains in {wall_s:.0f} s "
          f"({cpu_s:.0f} s of flights on {args.jobs} workers)")
    if args.case or args.quick or args.pilot_gain:
        return
    out = {
        "gains": AssistGains().params(),
        "pilot_gains": list(gains),
        "wall_s": round(wall_s, 1),
        "worst": {k: {**w, "value": _json_value(w["value"])} for k, w in worst(results).items()},
        "cases": {c: {format(g, "g"): {k: _json_value(v) for k, v in f.items()}
                      for g, f in by_gain.items()} for c, by_gain in results.items()},
        "left_mode": {c: {format(g, "g"): m for g, m in by_gain.items() if m}
                      for c, by_gain in left.items() if any(by_gain.values())},
    }
    RESULTS.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {RESULTS.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
