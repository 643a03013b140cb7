"""The latency floor: the least a Python MAVLink relay can do between the same two peers.

Parses each datagram with pymavlink and, for each MANUAL_CONTROL, sends one
RC_CHANNELS_OVERRIDE built from the sticks by plain arithmetic: no allocation, no asyncio, no
router, no logging. `bench/e2e.py` runs it next to the daemon with the same sender and receiver
code, and reports every daemon latency as a ratio to this one.

Run: ``python bench/floor_relay.py --listen 127.0.0.1:0 --to 127.0.0.1:PORT``; prints the bound
port on the first line of stdout, then relays until SIGTERM/SIGINT. ``--stage-file PATH``
records, per MANUAL_CONTROL, when ``recv`` returned and when the ``send`` began
(CLOCK_MONOTONIC ns, as JSON at exit) for bench/e2e_stages.py.
"""

from __future__ import annotations

import argparse
import json
import signal
import socket
import sys
import time
from types import FrameType

from pymavlink.dialects.v20 import common as mavlink2

_IGNORE_HIGH = 0  # channels 9..18: 0 = ignore (common.xml), as the daemon sends
_AXIS_ABSENT = 32767


def channels(x: int, y: int, z: int, r: int) -> list[int]:
    """Six thruster PWMs (µs) on channels 9..14 straight from the sticks: a fixed linear map."""
    def pwm(v: int) -> int:
        return 1500 if v == _AXIS_ABSENT else 1500 + v // 4

    return [pwm(x), pwm(y), pwm(z - 500), pwm(r), pwm(x + y), pwm(x - y)]


def _stop(signum: int, frame: FrameType | None) -> None:
    raise SystemExit(0)


def main(argv: list[str] | None = None) -> int:
    """Relay until SIGTERM/SIGINT; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--listen", default="127.0.0.1:0", help="HOST:PORT to receive on")
    parser.add_argument("--to", required=True, help="HOST:PORT of the autopilot peer")
    parser.add_argument("--system-id", type=int, default=1)
    parser.add_argument("--component-id", type=int, default=191)
    parser.add_argument("--stage-file", default=None)
    args = parser.parse_args(argv)
    host, port = args.listen.rsplit(":", 1)
    to_host, to_port = args.to.rsplit(":", 1)
    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((host, int(port)))
    # a second, connected socket towards the autopilot, as the daemon's udpout link
    out_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    out_sock.connect((to_host, int(to_port)))
    sys.stdout.write(f"{sock.getsockname()[1]}\n")
    sys.stdout.flush()

    rx = mavlink2.MAVLink(None)
    rx.robust_parsing = True
    tx = mavlink2.MAVLink(None, srcSystem=args.system_id, srcComponent=args.component_id)
    ignore_low = [65535] * 8  # channels 1..8: UINT16_MAX = ignore
    tail = [_IGNORE_HIGH] * 4  # channels 15..18
    stages: list[tuple[int, int]] | None = None if args.stage_file is None else []
    clock = time.perf_counter_ns
    try:
        while True:
            data = sock.recv(65535)
            t_recv = clock() if stages is not None else 0
            for msg in rx.parse_buffer(data) or ():
                if msg.get_type() != "MANUAL_CONTROL":
                    continue
                out = mavlink2.MAVLink_rc_channels_override_message(
                    args.system_id, 1, *ignore_low, *channels(msg.x, msg.y, msg.z, msg.r), *tail
                )
                frame = out.pack(tx)
                tx.seq = (tx.seq + 1) & 0xFF
                if stages is not None:
                    stages.append((t_recv, clock()))
                try:  # noqa: SIM105 (a bare try is cheaper than contextlib.suppress)
                    out_sock.send(frame)
                except OSError:
                    pass  # nobody listening yet (ICMP unreachable): the bench counts losses
    except SystemExit:
        return 0
    finally:
        sock.close()
        out_sock.close()
        if stages is not None:
            with open(args.stage_file, "w") as f:
                json.dump(stages, f)


if __name__ == "__main__":
    sys.exit(main())
