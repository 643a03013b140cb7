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

Prints the median of each part in µs over the changes the handler answered at once, and the
stage medians over every input; writes bench/results/e2e_stages.json. The timers cost about
0.2 µs each (about 2 µs per input). Not a test.
"""

from __future__ import annotations

import argparse
import json
import os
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
from bench.e2e_change import Ground, Target, calibrate, run_segment  # noqa: E402
from bench.e2e_host import udp_socket  # noqa: E402
from tests.support.procs import start_daemon  # noqa: E402

RESULTS = ROOT / "bench" / "results" / "e2e_stages.json"
STAGES = ("decode", "route", "order", "pilot", "assist_update", "allocate", "assists_allocate",
          "output_send", "sendto", "on_manual_control", "handler")


def split(changes: list[tuple[int, float]], rows: list[dict[str, int]],
          period_ns: int) -> dict[str, list[float]]:
    """Per change answered at once by the handler of its own first frame: the parts in µs."""
    rx = np.array([r["rx_ns"] for r in rows], dtype=np.int64)
    parts: dict[str, list[float]] = {k: [] for k in ("total", "loopback_in", "wake",
                                                      "until_send", "send_to_receipt")}
    for t_ns, lat_us in changes:
        i = int(np.searchsorted(rx, t_ns))
        if i >= len(rows) or rx[i] - t_ns > period_ns or "send_ns" not in rows[i]:
            continue
        row, answer_ns = rows[i], t_ns + round(lat_us * 1000)
        if row["send_ns"] > answer_ns:
            continue  # answered by another frame
        parts["total"].append(lat_us)
        parts["loopback_in"].append((row["rx_ns"] - t_ns) / 1000)
        parts["wake"].append((row["entry_ns"] - row["rx_ns"]) / 1000)
        parts["until_send"].append((row["send_ns"] - row["entry_ns"]) / 1000)
        parts["send_to_receipt"].append((answer_ns - row["send_ns"]) / 1000)
    return parts


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=50.0)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--variant", default="", help=f"one of {', '.join(VARIANTS)}")
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args()
    tmp = tempfile.TemporaryDirectory(prefix="e2e-stages-")
    stage_file = Path(tmp.name) / "stages.json"
    hook = str(ROOT / "bench" / "stage_hook")
    env = {"ROVALLOC_STAGE_FILE": str(stage_file),
           "PYTHONPATH": os.pathsep.join([hook, *filter(None, [os.environ.get("PYTHONPATH")])]),
           **VARIANTS.get(args.variant, {})}
    ap = udp_socket()
    stop = threading.Event()
    daemon = start_daemon(Path(tmp.name), autopilot_port=ap.getsockname()[1],
                          config=DAEMON_CONFIG, env=env)
    try:
        play_autopilot(ap, daemon, stop)
        target = Target("daemon", daemon.proc.pid, connect(daemon.gcs_address[1]), ap)
        ground = Ground()
        calibrate(target, ground)
        run_segment(target, [], ground, args.rate, 2.0)  # warm-up
        seg = run_segment(target, [], ground, args.rate, args.seconds)
    finally:
        stop.set()
        daemon.stop()
    rows: list[dict[str, int]] = json.loads(stage_file.read_text())
    tmp.cleanup()
    rows.sort(key=lambda r: r["rx_ns"])
    changes = list(zip(seg.change_ns, seg.latency_us.tolist(), strict=True))
    parts = split(changes, rows, round(1e9 / args.rate))
    per_input = {k: float(np.median([r.get(k, 0) for r in rows])) / 1000 for k in STAGES}
    report: dict[str, Any] = {
        "command": " ".join(["bench/e2e_stages.py", *sys.argv[1:]]),
        "time_unix": time.time(), "loadavg_after": os.getloadavg(), "rate_hz": args.rate,
        "variant": args.variant or "daemon", "inputs": len(rows),
        "changes": len(changes), "changes_split": len(parts["total"]),
        "per_change_median_us": {k: float(np.median(v)) if v else float("nan")
                                 for k, v in parts.items()},
        "per_input_stage_median_us": per_input,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(report, indent=2) + "\n")
    print(f"{report['variant']} at {args.rate:.0f} Hz: {len(rows)} inputs, {len(changes)} changes "
          f"({len(parts['total'])} answered at once by their own frame)")
    print("per change, median µs: " + ", ".join(
        f"{k} {v:.0f}" for k, v in report["per_change_median_us"].items()))
    print("per input, stage median µs: " + ", ".join(f"{k} {v:.1f}" for k, v in per_input.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
