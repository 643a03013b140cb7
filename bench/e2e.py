"""End-to-end latency of the real daemon, as a ratio to a minimal relay measured in the same run.

Run: `make bench-e2e` (or `.venv/bin/python bench/e2e.py [--time-scale 1.0]`, about 2 minutes).
Prints a table and writes bench/results/e2e.json. Not a test: the numbers depend on the machine.

Set-up, all on 127.0.0.1: this process is both the ground station (it sends MANUAL_CONTROL) and
the autopilot (it receives the thruster commands), so one monotonic clock stamps both ends.
Two targets sit in between, each with its own sender and receiver socket: the real daemon
(`rovalloc run`, started by tests/support/procs.py, armed, RC_CHANNELS_OVERRIDE output) and
the floor, `bench/floor_relay.py` (parse with pymavlink, send one RC_CHANNELS_OVERRIDE back, no
allocation, no asyncio). Both are driven by the same code.

Matching: the sticks cycle through K phases (x = -500 + 25·k, r = 200), so consecutive inputs
always command different PWMs. A calibration pass sends each phase once and records the payload
bytes each target answers with, giving payload → phase. Both relays answer in input order (one
socket each way, loopback keeps order), so a received RC_CHANNELS_OVERRIDE of phase k belongs
to the first unmatched input of phase k at or after the last matched one; a frame with the same
phase as the last match is a repeat (the daemon's refresh frames at output.rate_hz repeat the
command in force), and inputs skipped over are lost. Any stall is tolerated as long as fewer
than K consecutive answers go missing. Frames not in the table (neutral in failsafe between
segments) are counted as unknown. The daemon's payloads are also checked against the public
allocator.

Order: per rate, floor and daemon alternate twice (ABAB) so machine drift cancels, each segment
with a one-second warm-up that is not measured. CPU comes from /proc/<pid>/schedstat (ns on CPU)
over the measured windows only, peak RSS from VmHWM. The hold test sends 1000 Hz to the daemon
for 10 s and samples its GCS socket's receive queue in /proc/net/udp.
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
from bench.e2e_host import (  # noqa: E402
    proc_status_kb,
    steal_s,
    udp_socket,
    udp_socket_info,
)
from bench.e2e_match import (  # noqa: E402
    WARMUP_S,
    Ground,
    K,
    Segment,
    Target,
    calibrate,
    idle_rate,
    phase_sticks,
    pooled,
    run_segment,
    stats,
)
from mavlink_bridge import rc_channels_override  # noqa: E402
from tests.support.fake_autopilot import PASSTHROUGH_SETUP  # noqa: E402
from tests.support.procs import (  # noqa: E402
    VEHICLE_FILE,
    DaemonProcess,
    expected_allocation,
    start_daemon,
)

RATES_HZ = (50, 400, 1000)
MEASURE_S = {50: 10.0, 400: 6.0, 1000: 6.0}  # per segment; two segments per target and rate
HOLD_S = 10.0
IDLE_S = 5.0
RESULTS = ROOT / "bench" / "results" / "e2e.json"
# rc_override from our own system id: the fast path, on the floor relay's channels 9..14
DAEMON_CONFIG = {"arming": {"start_armed": True}, "telemetry": {"counters_log_s": 60.0},
                 "output": {"mode": "rc_override", "source_system": 1}}
# what the daemon's preflight reads, answered as an ArduSub set up for that mode would
AUTOPILOT_PARAMS = {**PASSTHROUGH_SETUP, "MAV_GCS_SYSID": 1.0}


def check_daemon_payloads(target: Target) -> bool:
    """True if the daemon's phase payloads are exactly what the public allocator commands."""
    vehicle = load_vehicle(VEHICLE_FILE)
    enc = mavlink2.MAVLink(None, srcSystem=1, srcComponent=191)
    full = np.array([100.0, 100.0, 80.0, 4.0, 0.2, 15.0])  # daemon.yaml full_stick defaults
    by_phase = {k: p for p, k in target.table.items()}
    for k in range(K):
        x, _, _, r = phase_sticks(k)
        tau = [full[0] * (x / 1000.0), 0.0, 0.0, 0.0, 0.0, full[5] * (r / 1000.0)]
        pwm = expected_allocation(vehicle, tau).pwm_us
        msg = rc_channels_override(1, 1, {9 + j: int(p) for j, p in enumerate(pwm)})
        frame = msg.pack(enc)
        if frame[10 : 10 + frame[1]] != by_phase[k]:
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-scale", type=float, default=1.0,
                        help="multiply every measured duration (0.2 for a quick look)")
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args()
    scale = args.time_scale
    ground = Ground()
    floor_ap, daemon_ap = udp_socket(), udp_socket()
    floor_proc = start_floor(floor_ap.getsockname()[1])
    assert floor_proc.stdout is not None
    floor_port = int(floor_proc.stdout.readline())
    tmp = tempfile.TemporaryDirectory(prefix="e2e-")
    steal0, wall0 = steal_s(), time.monotonic()
    daemon: DaemonProcess | None = None
    stop_beats = threading.Event()
    try:
        daemon = start_daemon(Path(tmp.name), autopilot_port=daemon_ap.getsockname()[1],
                              config=DAEMON_CONFIG)
        play_autopilot(daemon_ap, daemon, stop_beats)
        targets = [
            Target("floor", floor_proc.pid, connect(floor_port), floor_ap),
            Target("daemon", daemon.proc.pid, connect(daemon.gcs_address[1]), daemon_ap),
        ]
        try:
            # the instrument only (the relays are started already and keep nice 0): prompt
            # wake-ups keep its timestamps honest on a busy machine
            os.setpriority(os.PRIO_PROCESS, 0, -5)
            nice = -5
        except OSError:
            nice = 0
        for target in targets:
            calibrate(target, ground)
        matches = check_daemon_payloads(targets[1])
        time.sleep(1.5)  # the failsafe takes over: neutral refresh only
        idle = idle_rate(targets[1], IDLE_S * scale)
        socks = {t.name: [t.ap, t.gcs] for t in targets}

        def others(t: Target) -> list[socket.socket]:
            return [s for u in targets if u is not t for s in socks[u.name]]

        for target in targets:  # warm both up (imports, caches, CPU frequency)
            run_segment(target, others(target), ground, 400, 2.0 * scale)
        results: dict[str, Any] = {}
        for rate in RATES_HZ:
            segs: dict[str, list[Segment]] = {"floor": [], "daemon": []}
            for _ in range(2):  # ABAB
                for target in targets:
                    segs[target.name].append(
                        run_segment(target, others(target), ground, rate, MEASURE_S[rate] * scale))
            floor, dmn = pooled(segs["floor"]), pooled(segs["daemon"])
            results[str(rate)] = {
                "floor": floor,
                "daemon": dmn,
                "ratio": {k: dmn[f"{k}_us"] / floor[f"{k}_us"]
                          for k in ("p50", "p95", "p99", "max")},
            }
        dtarget, gcs_port = targets[1], daemon.gcs_address[1]
        time.sleep(1.5)  # the status file (1 Hz) catches up with the last segment
        before, drops0 = daemon.status(), udp_socket_info(gcs_port)[1]
        hold = run_segment(dtarget, others(dtarget), ground, 1000, HOLD_S * scale,
                           rx_port=gcs_port)
        time.sleep(1.5)
        status, drops1 = daemon.status(), udp_socket_info(gcs_port)[1]
        received = status["links"]["gcs"]["datagrams"] - before["links"]["gcs"]["datagrams"]
        lat = hold.latency_us
        first, last = lat[: min(1000, lat.size)], lat[-min(1000, lat.size):]
        pid = daemon.proc.pid
        report = {
            "command": "bench/e2e.py" + (f" --time-scale {scale}" if scale != 1.0 else ""),
            "time_unix": time.time(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "bench_nice": nice,
            "loadavg_after": os.getloadavg(),
            # vCPU time taken by the host: the multi-ms stalls in every p99 and max, floor's too
            "steal_ms_per_s": 1000.0 * (steal_s() - steal0) / (time.monotonic() - wall0),
            "method": "one process sends MANUAL_CONTROL and receives RC_CHANNELS_OVERRIDE; "
                      f"{K} stick phases, payload -> phase table from calibration; ABAB; "
                      f"{WARMUP_S:.0f} s warm-up per segment",
            "daemon_outputs_match_allocator": matches,
            "daemon_idle": idle,
            "rates": results,
            "hold_1000hz": {
                "seconds": HOLD_S * scale,
                **stats(lat),
                "sent": hold.sent,
                "lost": hold.lost,
                "sent_with_warmup": hold.sent_total,
                "daemon_received": received,
                "gcs_socket_drops": drops1 - drops0,
                "p50_first_1000_us": float(np.median(first)) if first.size else float("nan"),
                "p50_last_1000_us": float(np.median(last)) if last.size else float("nan"),
                "gcs_rx_queue_max_bytes": hold.rx_queue_max_b,
                "cpu_pct_of_one_core": 100.0 * hold.cpu_s / hold.wall_s,
            },
            "daemon": {
                "peak_rss_mb": proc_status_kb(pid, "VmHWM") / 1024.0,
                "rss_mb": proc_status_kb(pid, "VmRSS") / 1024.0,
                "counters": {k: status.get(k) for k in ("daemon", "output")},
                "gcs_link": status.get("links", {}).get("gcs"),
            },
        }
    finally:
        stop_beats.set()
        if daemon is not None:
            daemon.stop()
        floor_proc.terminate()
        floor_proc.wait(5)
        tmp.cleanup()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(report, indent=2) + "\n")
    print_table(report)
    return 0


def print_table(report: dict[str, Any]) -> None:
    print(f"{'rate':>6} {'who':>7} {'p50 µs':>8} {'p95 µs':>8} {'p99 µs':>8} {'max µs':>8} "
          f"{'p50 ×':>6} {'p99 ×':>6} {'lost':>5} {'out Hz':>7} {'CPU %':>6}")
    for rate, r in report["rates"].items():
        for who in ("floor", "daemon"):
            s = r[who]
            ratio = r["ratio"] if who == "daemon" else {"p50": 1.0, "p99": 1.0}
            print(f"{rate:>6} {who:>7} {s['p50_us']:8.0f} {s['p95_us']:8.0f} {s['p99_us']:8.0f} "
                  f"{s['max_us']:8.0f} {ratio['p50']:6.2f} {ratio['p99']:6.2f} {s['lost']:5d} "
                  f"{s['out_hz']:7.1f} {s['cpu_pct_of_one_core']:6.1f}")
    idle = report["daemon_idle"]
    print(f"daemon idle (no input, neutral refresh): {idle['hz']:.2f} Hz over "
          f"{idle['seconds']:.0f} s, longest gap {idle['max_gap_ms']:.1f} ms")
    h = report["hold_1000hz"]
    print(f"hold 1000 Hz {h['seconds']:.0f} s (+1 s warm-up): sent {h['sent_with_warmup']}, "
          f"daemon received "
          f"{h['daemon_received']}, socket drops {h['gcs_socket_drops']}, lost {h['lost']}, "
          f"p50 first/last {h['p50_first_1000_us']:.0f}/{h['p50_last_1000_us']:.0f} µs, "
          f"GCS rx queue max {h['gcs_rx_queue_max_bytes']} B, CPU {h['cpu_pct_of_one_core']:.0f} %")
    d = report["daemon"]
    print(f"daemon peak RSS {d['peak_rss_mb']:.1f} MB; outputs match allocator: "
          f"{report['daemon_outputs_match_allocator']}; host steal "
          f"{report['steal_ms_per_s']:.1f} ms/s")


if __name__ == "__main__":
    sys.exit(main())
