"""End-to-end latency per stick change of the real daemon, beside a minimal relay in the same run.

Run: `make bench-e2e` (or `.venv/bin/python bench/e2e.py [--time-scale 1.0]`, about 3 minutes).
Prints a table and writes bench/results/e2e.json. Not a test: the numbers depend on the machine.

Set-up, all on 127.0.0.1: this process is both the ground station (it streams MANUAL_CONTROL)
and the autopilot (it receives the thruster commands), so one monotonic clock stamps both ends.
Between them sit relays, each with its own sender and receiver socket and driven by the same
code: the real daemon (`rovalloc run`, started by tests/support/procs.py, armed,
RC_CHANNELS_OVERRIDE output) and the floor, `bench/floor_relay.py` (parse with pymavlink, send
one RC_CHANNELS_OVERRIDE back, no allocation, no asyncio). `--variants` adds daemons built
another way (the reference allocation path, pymavlink's own codec) to the same rotation.

What is measured (bench/e2e_change.py): the ground station streams at 50, 400 and 1000 Hz and
moves the stick to another position every 120–220 ms (random); a change's latency is the time
from the first frame of the new position to the first thruster command that carries it. The
daemon paces its output and supersedes inputs by design; neither can fool this figure.

Order: per rate, the targets take turns twice (ABAB) so machine drift cancels, each segment
with a one-second warm-up that is not measured. CPU comes from /proc/<pid>/schedstat (ns on CPU)
over the measured windows only, peak RSS from VmHWM. The hold test streams 1000 Hz to the
daemon for 10 s and samples its GCS socket's receive queue in /proc/net/udp.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import select
import socket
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

from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from allocator import load_vehicle  # noqa: E402
from bench.e2e_change import (  # noqa: E402
    POSITIONS,
    WARMUP_S,
    Ground,
    Segment,
    Target,
    calibrate,
    idle_rate,
    pooled,
    run_segment,
    stats,
)
from bench.e2e_host import (  # noqa: E402
    proc_status_kb,
    steal_s,
    udp_socket,
    udp_socket_info,
)
from tests.support.fake_autopilot import PASSTHROUGH_SETUP  # noqa: E402
from tests.support.procs import (  # noqa: E402
    VEHICLE_FILE,
    DaemonProcess,
    expected_allocation,
    start_daemon,
)

RATES_HZ = (50, 400, 1000)
MEASURE_S = 12.0  # per segment; two segments per target and rate: about 140 changes
HOLD_S = 10.0
IDLE_S = 5.0
RESULTS = ROOT / "bench" / "results" / "e2e.json"
# rc_override from our own system id, on the floor relay's channels 9..14
DAEMON_CONFIG = {"arming": {"start_armed": True}, "telemetry": {"counters_log_s": 60.0},
                 "output": {"mode": "rc_override", "source_system": 1}}
# what the daemon's preflight reads, answered as an ArduSub set up for that mode would
AUTOPILOT_PARAMS = {**PASSTHROUGH_SETUP, "MAV_GCS_SYSID": 1.0}
#: daemons built another way, by the environment they start with (--variants)
VARIANTS = {
    "reference_alloc": {"ROVALLOC_REFERENCE_PATH": "1"},
    "pymavlink_codec": {"ROVALLOC_PYMAVLINK_CODEC": "1"},
}
STAT_KEYS = ("p50", "p90", "p99", "max")


def check_daemon_payloads(target: Target) -> bool:
    """True if the daemon's PWMs for every stick position are what the public allocator
    commands."""
    vehicle = load_vehicle(VEHICLE_FILE)
    full = np.array([100.0, 100.0, 80.0, 4.0, 0.2, 15.0])  # daemon.yaml full_stick defaults
    for (x, y, _, r), answered in zip(POSITIONS, target.table, strict=True):
        tau = [full[0] * (x / 1000.0), full[1] * (y / 1000.0), 0.0, 0.0, 0.0,
               full[5] * (r / 1000.0)]
        if tuple(int(p) for p in expected_allocation(vehicle, tau).pwm_us) != answered:
            return False
    return True


def play_autopilot(sock: socket.socket, daemon: DaemonProcess, stop: threading.Event) -> None:
    """ArduSub's part of the daemon's preflight on `sock`, until the daemon is armed; then its
    HEARTBEAT from a thread until `stop` (the daemon disarms when the autopilot's is lost)."""
    status = daemon.wait_status(lambda st: "autopilot" in st.get("links", {}))
    to = tuple(status["links"]["autopilot"]["local_address"])
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True

    def beat() -> None:
        sock.sendto(mav.heartbeat_encode(mavlink2.MAV_TYPE_SUBMARINE,
                                         mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4).pack(mav),
                    to)

    deadline = time.monotonic() + 20.0
    beat()
    while not daemon.status().get("armed"):
        if time.monotonic() > deadline:
            raise RuntimeError(f"the daemon's preflight did not pass:\n{daemon.log_text()}")
        select.select([sock], [], [], 0.05)
        while True:
            try:
                data = sock.recv(65535)
            except BlockingIOError:
                break
            for msg in parser.parse_buffer(data) or []:
                name = getattr(msg, "param_id", None)
                if msg.get_type() == "PARAM_REQUEST_READ" and name in AUTOPILOT_PARAMS:
                    sock.sendto(mav.param_value_encode(name.encode(), AUTOPILOT_PARAMS[name], 9,
                                                       len(AUTOPILOT_PARAMS), 0).pack(mav), to)
        beat()

    def beats() -> None:
        while not stop.wait(0.5):
            beat()

    threading.Thread(target=beats, name="autopilot-heartbeat", daemon=True).start()


def start_floor(ap_port: int) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, str(ROOT / "bench" / "floor_relay.py"), "--to", f"127.0.0.1:{ap_port}"],
        stdout=subprocess.PIPE, text=True, cwd=ROOT)


def connect(port: int) -> socket.socket:
    sock = udp_socket()
    sock.connect(("127.0.0.1", port))
    return sock


def ratios(who: dict[str, Any], floor: dict[str, Any]) -> dict[str, float]:
    return {k: who[f"{k}_us"] / floor[f"{k}_us"] for k in STAT_KEYS}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-scale", type=float, default=1.0,
                        help="multiply every measured duration (0.2 for a quick look)")
    parser.add_argument("--variants", default="",
                        help=f"comma-separated daemon variants to add: {', '.join(VARIANTS)}")
    parser.add_argument("--noise", type=int, default=0,
                        help="± counts of joystick noise on every axis of every frame")
    parser.add_argument("--rates", default=",".join(str(r) for r in RATES_HZ))
    parser.add_argument("--no-hold", action="store_true", help="skip the 1000 Hz hold")
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args()
    scale = args.time_scale
    variants = [v for v in args.variants.split(",") if v]
    for v in variants:
        if v not in VARIANTS:
            parser.error(f"unknown variant {v!r}")
    rates = [int(r) for r in args.rates.split(",")]
    ground = Ground(noise=args.noise)
    floor_ap = udp_socket()
    floor_proc = start_floor(floor_ap.getsockname()[1])
    assert floor_proc.stdout is not None
    floor_port = int(floor_proc.stdout.readline())
    tmp = tempfile.TemporaryDirectory(prefix="e2e-")
    steal0, wall0 = steal_s(), time.monotonic()
    daemons: dict[str, DaemonProcess] = {}
    stop_beats = threading.Event()
    try:
        targets = [Target("floor", floor_proc.pid, connect(floor_port), floor_ap)]
        for name in ["daemon", *variants]:
            ap = udp_socket()
            directory = Path(tmp.name) / name
            directory.mkdir()
            daemon = start_daemon(directory, autopilot_port=ap.getsockname()[1],
                                  config=DAEMON_CONFIG, env=VARIANTS.get(name, {}))
            daemons[name] = daemon
            play_autopilot(ap, daemon, stop_beats)
            targets.append(Target(name, daemon.proc.pid, connect(daemon.gcs_address[1]), ap))
        try:
            # the instrument only (the relays are started already and keep nice 0): prompt
            # wake-ups keep its timestamps honest on a busy machine
            os.setpriority(os.PRIO_PROCESS, 0, -5)
            nice = -5
        except OSError:
            nice = 0
        for target in targets:
            calibrate(target, ground)
        matches = {t.name: check_daemon_payloads(t) for t in targets if t.name != "floor"}
        time.sleep(1.5)  # the failsafe takes over: neutral refresh only
        idle = idle_rate(targets[1], IDLE_S * scale)
        socks = {t.name: [t.ap, t.gcs] for t in targets}

        def others(t: Target) -> list[socket.socket]:
            return [s for u in targets if u is not t for s in socks[u.name]]

        for target in targets:  # warm every target up (imports, caches, CPU frequency)
            run_segment(target, others(target), ground, 400, 2.0 * scale)
        results: dict[str, Any] = {}
        for rate in rates:
            segs: dict[str, list[Segment]] = {t.name: [] for t in targets}
            for _ in range(2):  # ABAB
                for target in targets:
                    segs[target.name].append(
                        run_segment(target, others(target), ground, rate, MEASURE_S * scale))
            row = {name: pooled(s) for name, s in segs.items()}
            row["ratio"] = {name: ratios(row[name], row["floor"]) for name in segs
                            if name != "floor"}
            results[str(rate)] = row
        hold = hold_test(daemons["daemon"], targets[1], others(targets[1]), ground,
                         HOLD_S * scale) if not args.no_hold else None
        report = {
            "command": " ".join(["bench/e2e.py", *sys.argv[1:]]),
            "time_unix": time.time(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "bench_nice": nice,
            "loadavg_after": os.getloadavg(),
            # vCPU time taken by the host: the multi-ms stalls in every p99 and max, floor's too
            "steal_ms_per_s": 1000.0 * (steal_s() - steal0) / (time.monotonic() - wall0),
            "method": "latency per stick change: one process streams MANUAL_CONTROL and receives "
                      "RC_CHANNELS_OVERRIDE; the stick moves between "
                      f"{len(POSITIONS)} positions every 120-220 ms; a change's latency is from "
                      "its first frame to the first command carrying the new position; ABAB; "
                      f"{WARMUP_S:.0f} s warm-up per segment",
            "noise_counts": args.noise,
            "daemon_outputs_match_allocator": matches,
            "daemon_idle": idle,
            "rates": results,
            "hold_1000hz": hold,
            "daemon": {name: {"peak_rss_mb": proc_status_kb(d.proc.pid, "VmHWM") / 1024.0,
                              "rss_mb": proc_status_kb(d.proc.pid, "VmRSS") / 1024.0}
                       for name, d in daemons.items()},
        }
    finally:
        stop_beats.set()
        for daemon in daemons.values():
            daemon.stop()
        floor_proc.terminate()
        floor_proc.wait(5)
        tmp.cleanup()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(report, indent=2) + "\n")
    print_table(report)
    return 0


def hold_test(daemon: DaemonProcess, target: Target, others: list[socket.socket],
              ground: Ground, seconds: float) -> dict[str, Any]:
    """1000 Hz to the daemon for `seconds`: does anything queue, drop or slow down over time?"""
    gcs_port = daemon.gcs_address[1]
    time.sleep(1.5)  # the status file (1 Hz) catches up with the last segment
    before, drops0 = daemon.status(), udp_socket_info(gcs_port)[1]
    hold = run_segment(target, others, ground, 1000, seconds, rx_port=gcs_port)
    time.sleep(1.5)
    status, drops1 = daemon.status(), udp_socket_info(gcs_port)[1]
    lat = hold.latency_us
    third = max(lat.size // 3, 1)
    return {
        "seconds": seconds,
        **stats(lat),
        "changes": hold.changes,
        "missed": hold.missed,
        "sent_with_warmup": hold.sent_total,
        "daemon_received": status["links"]["gcs"]["datagrams"]
        - before["links"]["gcs"]["datagrams"],
        "gcs_socket_drops": drops1 - drops0,
        "p50_first_third_us": float(np.median(lat[:third])) if lat.size else float("nan"),
        "p50_last_third_us": float(np.median(lat[-third:])) if lat.size else float("nan"),
        "gcs_rx_queue_max_bytes": hold.rx_queue_max_b,
        "cpu_pct_of_one_core": 100.0 * hold.cpu_s / hold.wall_s,
        "out_hz": hold.frames / hold.wall_s,
        "counters": {k: status.get(k) for k in ("daemon", "output")},
    }


def print_table(report: dict[str, Any]) -> None:
    print(f"latency per stick change (µs); noise ±{report['noise_counts']} counts")
    print(f"{'rate':>6} {'who':>16} {'p50':>7} {'p90':>7} {'p99':>7} {'max':>7} "
          f"{'p50 ×':>6} {'p90 ×':>6} {'p99 ×':>6} {'chg':>4} {'miss':>4} {'out Hz':>7} "
          f"{'CPU %':>6}")
    for rate, row in report["rates"].items():
        for who, s in row.items():
            if who == "ratio":
                continue
            r = row["ratio"].get(who, dict.fromkeys(STAT_KEYS, 1.0))
            print(f"{rate:>6} {who:>16} {s['p50_us']:7.0f} {s['p90_us']:7.0f} "
                  f"{s['p99_us']:7.0f} {s['max_us']:7.0f} {r['p50']:6.2f} {r['p90']:6.2f} "
                  f"{r['p99']:6.2f} {s['changes']:4d} {s['missed']:4d} {s['out_hz']:7.1f} "
                  f"{s['cpu_pct_of_one_core']:6.1f}")
    idle = report["daemon_idle"]
    print(f"daemon idle (no input, neutral refresh): {idle['hz']:.2f} Hz over "
          f"{idle['seconds']:.0f} s, longest gap {idle['max_gap_ms']:.1f} ms")
    h = report["hold_1000hz"]
    if h is not None:
        print(f"hold 1000 Hz {h['seconds']:.0f} s (+1 s warm-up): sent {h['sent_with_warmup']}, "
              f"daemon received {h['daemon_received']}, socket drops {h['gcs_socket_drops']}, "
              f"{h['changes']} changes ({h['missed']} missed), p50 first/last third "
              f"{h['p50_first_third_us']:.0f}/{h['p50_last_third_us']:.0f} µs, max "
              f"{h['max_us']:.0f} µs, out {h['out_hz']:.1f} Hz, GCS rx queue max "
              f"{h['gcs_rx_queue_max_bytes']} B, CPU {h['cpu_pct_of_one_core']:.0f} %")
    for name, d in report["daemon"].items():
        print(f"{name} peak RSS {d['peak_rss_mb']:.1f} MB; outputs match allocator: "
              f"{report['daemon_outputs_match_allocator'][name]}")
    print(f"host steal {report['steal_ms_per_s']:.1f} ms/s, load after "
          f"{' '.join(f'{x:.1f}' for x in report['loadavg_after'])}")


if __name__ == "__main__":
    sys.exit(main())
