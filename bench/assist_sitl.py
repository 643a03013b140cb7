"""The daemon's assists against ArduSub's own, both flying ArduSub SITL: one table per run.

    ARDUSUB_SITL=~/.cache/ardupilot/build/sitl/bin/ardusub \\
        .venv/bin/python bench/assist_sitl.py [--frame vectored|vectored_6dof|both] [--runs N] \\
        [--traces DIR]

Each run boots a fresh SITL on the frame (``bluerov2.yaml`` for ``vectored``,
``bluerov2_heavy.yaml`` for ``vectored_6dof``), sets it up with ``setup-autopilot --apply``,
then flies the manoeuvres of tests/sitl/assist_flights.py three times: twice with the daemon's
DEPTH HOLD / STABILIZE (one parameter file, the daemon restarted in between: a vehicle new to the
assists, then the same vehicle once it has flown and they kept what it taught them), then with
ArduSub's ALT_HOLD / STABILIZE. Real time: a run takes about seven minutes.
Prints a table and writes bench/results/assist_sitl.json. With ``--traces DIR``, also
DIR/<frame>-<run>-<pilot>.json: each manoeuvre's depth, attitude and outputs at 10 Hz, the
daemon's status ``assist`` section at 2 Hz and its log, to read an oscillation from. Exits 2,
saying why, without ``ARDUSUB_SITL``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from dataclasses import asdict, fields
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import pytest  # noqa: E402

from tests.sitl.assist_flights import (  # noqa: E402
    FRAMES,
    TARGETS,
    Figures,
    Record,
    fly_ardusub,
    fly_daemon,
    plant,
    shortfalls,
)

RESULTS = ROOT / "bench" / "results" / "assist_sitl.json"


def _cell(value: object) -> str:
    return "-" if value is None else f"{value:.4f}" if isinstance(value, float) else str(value)


def table(frame: str, run: int, first: Figures, ours: Figures, theirs: Figures) -> str:
    lines = [f"frame {frame}, run {run}",
             f"  {'figure':30} {'1st flight':>10} {'daemon':>10} {'ArduSub':>10} {'target':>8}"]
    for f in fields(Figures):
        if f.name in ("pilot", "notes", "log", "trace"):
            continue
        target = TARGETS.get(f.name)
        lines.append(f"  {f.name:30} {_cell(getattr(first, f.name)):>10} "
                     f"{_cell(getattr(ours, f.name)):>10} "
                     f"{_cell(getattr(theirs, f.name)):>10} "
                     f"{'' if target is None else f'{target:g}':>8}")
    for figures in (first, ours, theirs):
        for note in figures.notes:
            lines.append(f"  note ({figures.pilot}): {note}")
        for line in figures.log:
            lines.append(f"  log ({figures.pilot}): {line}")
        for what, row in figures.trace.items():
            cells = " ".join(f"{v:8.3f}" for v in row)
            lines.append(f"  trace ({figures.pilot}) {what:24} {cells}")
    for short in shortfalls(ours, theirs):
        lines.append(f"  SHORT: {short}")
    return "\n".join(lines)


def write_traces(path: Path, records: dict[str, Record]) -> None:
    out = {name: {"series": record.series(), "status": record.status}
           for name, record in records.items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out) + "\n")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frame", choices=[*FRAMES, "both"], default="both")
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--traces", type=Path, help="write per-manoeuvre traces here")
    args = parser.parse_args()
    if not os.environ.get("ARDUSUB_SITL"):
        print("ARDUSUB_SITL is not set: name an ArduSub SITL binary to fly against",
              file=sys.stderr)
        return 2
    names = list(FRAMES) if args.frame == "both" else [args.frame]
    # Keep the other frames' runs of an earlier invocation.
    previous = json.loads(RESULTS.read_text()) if RESULTS.is_file() else []
    out = [entry for entry in previous if entry.get("frame") not in names]
    for name in names:
        for run in range(1, args.runs + 1):
            with tempfile.TemporaryDirectory(prefix="assist-sitl-") as tmp:
                work = Path(tmp)
                (work / "sitl").mkdir()
                (work / "daemon").mkdir()
                first_rec: dict[str, Record] = {}
                ours_rec: dict[str, Record] = {}
                theirs_rec: dict[str, Record] = {}
                keep = args.traces is not None
                try:
                    with plant(work / "sitl", FRAMES[name]) as sitl:
                        first, first_status = fly_daemon(sitl, FRAMES[name], work / "daemon",
                                                         first_rec if keep else None)
                        ours, status = fly_daemon(sitl, FRAMES[name], work / "daemon",
                                                  ours_rec if keep else None)
                        theirs = fly_ardusub(sitl, FRAMES[name], theirs_rec if keep else None)
                except pytest.skip.Exception as exc:
                    print(f"skipped: {exc}", file=sys.stderr)
                    return 2
            print(table(name, run, first, ours, theirs), flush=True)
            if args.traces is not None:
                write_traces(args.traces / f"{name}-{run}-daemon-first.json", first_rec)
                write_traces(args.traces / f"{name}-{run}-daemon.json", ours_rec)
                write_traces(args.traces / f"{name}-{run}-ardusub.json", theirs_rec)
            out.append({"frame": name, "run": run, "daemon_first_flight": asdict(first),
                        "daemon": asdict(ours), "ardusub": asdict(theirs),
                        "daemon_first_assist_status": first_status.get("assist"),
                        "daemon_assist_status": status.get("assist"),
                        "shortfalls_first_flight": shortfalls(first, theirs),
                        "shortfalls": shortfalls(ours, theirs)})
            RESULTS.parent.mkdir(parents=True, exist_ok=True)
            RESULTS.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {RESULTS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
