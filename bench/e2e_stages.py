"""Where the daemon's time per stick change goes: stage timers inside the real daemon.

Run: `.venv/bin/python bench/e2e_stages.py [--rate 50] [--seconds 20]`. Starts the daemon as
bench/e2e.py does, with bench/stage_hook on its PYTHONPATH (timers around decode, routing,
ordering, pilot mapping, the assists, allocation, encoding and the send), streams MANUAL_CONTROL
with the stick moving every 120–220 ms, and splits each change's latency on the one clock both
processes read (CLOCK_MONOTONIC):

    bench send → kernel receive (loopback in) → handler entry (event-loop wake-up and recvmsg)
    → the stages up to the thruster command's sendto → bench receive (the send syscall,
    loopback, the bench's own wake-up; the bench runs at nice -5, so its wake-up can preempt
    the daemon inside sendto: the send is timed from its start)

The floor relay (bench/floor_relay.py --stage-file) is split the same way in the same run
(ABAB), from when its recv returns to when its send begins. Prints the median of each part in
µs over the changes answered by their own frame, and the daemon's stage medians over every
input; writes bench/results/e2e_stages.json. The timers cost about
0.2 µs each (about 2 µs per input). Not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.e2e import DAEMON_CONFIG, VARIANTS, connect, play_autopilot  # noqa: E402
from bench.e2e_change import Ground, Segment, Target, calibrate, run_segment  # noqa: E402
from bench.e2e_host import udp_socket  # noqa: E402
from tests.support.procs import start_daemon  # noqa: E402

RESULTS = ROOT / "bench" / "results" / "e2e_stages.json"
STAGES = ("decode", "route", "order", "buttons", "pilot", "sticks", "shape", "assist_update",
          "allocate", "assists_allocate", "pacer", "output_send", "sendto", "on_manual_control",
          "handler")


def split(changes: list[tuple[int, float]], rows: list[dict[str, int]],
          period_ns: int) -> dict[str, list[float]]:
    """Per change answered at once by the handler of its own first frame: the parts in µs.
    `rows` (sorted by handler entry) hold entry_ns, send_ns and, from the daemon, rx_ns."""
    entry = np.array([r["entry_ns"] for r in rows], dtype=np.int64)
    parts: dict[str, list[float]] = {k: [] for k in ("total", "loopback_in", "to_handler",
                                                      "until_send", "send_to_receipt")}
    for t_ns, lat_us in changes:
        i = int(np.searchsorted(entry, t_ns))
        if i >= len(rows) or entry[i] - t_ns > period_ns or "send_ns" not in rows[i]:
            continue
        row, answer_ns = rows[i], t_ns + round(lat_us * 1000)
        if row["send_ns"] > answer_ns:
            continue  # answered by another frame
        parts["total"].append(lat_us)
        if "rx_ns" in row:
            parts["loopback_in"].append((row["rx_ns"] - t_ns) / 1000)
        parts["to_handler"].append((row["entry_ns"] - t_ns) / 1000)
        parts["until_send"].append((row["send_ns"] - row["entry_ns"]) / 1000)
        parts["send_to_receipt"].append((answer_ns - row["send_ns"]) / 1000)
    return parts


def medians(parts: dict[str, list[float]]) -> dict[str, float]:
    return {k: float(np.median(v)) if v else float("nan") for k, v in parts.items()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=50.0)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--variant", default="", help=f"one of {', '.join(VARIANTS)}")
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args()
    tmp = tempfile.TemporaryDirectory(prefix="e2e-stages-")
    stage_file, floor_file = Path(tmp.name) / "stages.json", Path(tmp.name) / "floor.json"
    hook = str(ROOT / "bench" / "stage_hook")
    env = {"ROVALLOC_STAGE_FILE": str(stage_file),
           "PYTHONPATH": os.pathsep.join([hook, *filter(None, [os.environ.get("PYTHONPATH")])]),
           **VARIANTS.get(args.variant, {})}
    ap, floor_ap = udp_socket(), udp_socket()
    stop = threading.Event()
    floor_proc = subprocess.Popen(
        [sys.executable, str(ROOT / "bench" / "floor_relay.py"), "--to",
         f"127.0.0.1:{floor_ap.getsockname()[1]}", "--stage-file", str(floor_file)],
        stdout=subprocess.PIPE, text=True, cwd=ROOT)
    assert floor_proc.stdout is not None
    floor = Target("floor", floor_proc.pid, connect(int(floor_proc.stdout.readline())), floor_ap)
    daemon = start_daemon(Path(tmp.name), autopilot_port=ap.getsockname()[1],
                          config=DAEMON_CONFIG, env=env)
    segs: dict[str, list[Segment]] = {"floor": [], "daemon": []}
    try:
        play_autopilot(ap, daemon, stop)
        target = Target("daemon", daemon.proc.pid, connect(daemon.gcs_address[1]), ap)
        ground = Ground()
        for t in (floor, target):
            calibrate(t, ground)
            run_segment(t, [], ground, args.rate, 2.0)  # warm-up
        for _ in range(2):  # ABAB
            for t in (floor, target):
                segs[t.name].append(run_segment(t, [], ground, args.rate, args.seconds / 2))
    finally:
        stop.set()
        daemon.stop()
        floor_proc.terminate()
        floor_proc.wait(5)
    rows: list[dict[str, int]] = json.loads(stage_file.read_text())
    floor_rows = [{"entry_ns": a, "send_ns": b} for a, b in json.loads(floor_file.read_text())]
    tmp.cleanup()
    period_ns = round(1e9 / args.rate)
    split_of = {}
    for name, who_rows in (("floor", floor_rows), ("daemon", rows)):
        who_rows.sort(key=lambda r: r["entry_ns"])
        changes = [c for seg in segs[name]
                   for c in zip(seg.change_ns, seg.latency_us.tolist(), strict=True)]
        split_of[name] = (len(changes), split(changes, who_rows, period_ns))
    per_input = {k: float(np.median([r.get(k, 0) for r in rows])) / 1000 for k in STAGES}
    report: dict[str, Any] = {
        "command": " ".join(["bench/e2e_stages.py", *sys.argv[1:]]),
        "time_unix": time.time(), "loadavg_after": os.getloadavg(), "rate_hz": args.rate,
        "variant": args.variant or "daemon", "daemon_inputs": len(rows),
        "per_change_median_us": {name: medians(parts) for name, (_, parts) in split_of.items()},
        "changes": {name: n for name, (n, _) in split_of.items()},
        "changes_split": {name: len(parts["total"]) for name, (_, parts) in split_of.items()},
        "daemon_per_input_stage_median_us": per_input,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(report, indent=2) + "\n")
    print(f"{report['variant']} at {args.rate:.0f} Hz, ABAB with the floor; changes split "
          f"(answered by their own frame) / measured: {report['changes_split']} / "
          f"{report['changes']}")
    for name, med in report["per_change_median_us"].items():
        print(f"{name:>7} per change, median µs: " + ", ".join(
            f"{k} {v:.0f}" for k, v in med.items() if v == v))
    print("daemon per input, stage median µs: " + ", ".join(
        f"{k} {v:.1f}" for k, v in per_input.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
