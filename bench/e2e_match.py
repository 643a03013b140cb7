"""Matching bench/e2e.py's answers to its inputs, and the statistics of what matched.

The sticks cycle through K phases (`phase_sticks`), so consecutive inputs always command
different PWMs; `calibrate` records the payload each target answers each phase with, and
`run_segment` sends at a rate and matches every RC_CHANNELS_OVERRIDE received to the first
unmatched input of its phase (the rules are in bench/e2e.py's docstring). `stats` and `pooled`
summarise the latencies of one target over its segments.
"""

from __future__ import annotations

import select
import socket
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from bench.e2e_host import cpu_ns, udp_socket_info

K = 40
WARMUP_S = 1.0
TAIL_S = 0.3
RC_OVERRIDE_ID = 70


def phase_sticks(k: int) -> tuple[int, int, int, int]:
    """(x, y, z, r) of phase k: never neutral, never the same PWMs twice in a row."""
    return (-500 + 25 * k, 0, 500, 200)


@dataclass
class Target:
    """One relay under test, with its own ground-station and autopilot sockets."""

    name: str
    pid: int
    gcs: socket.socket  # connected to the target's MANUAL_CONTROL port
    ap: socket.socket  # where the target sends thruster commands
    table: dict[bytes, int] = field(default_factory=dict)


@dataclass
class Segment:
    """What one run of inputs at one rate gave."""

    latency_us: np.ndarray
    sent: int
    lost: int
    repeats: int
    unknown: int
    cpu_s: float
    wall_s: float
    sent_total: int  # with the warm-up
    rx_queue_max_b: int = 0
    frames: int = 0  # RC_CHANNELS_OVERRIDE received in the measured window (all, repeats too)


class Ground:
    """MANUAL_CONTROL frames, pre-encoded so the sender does the same tiny work for everyone."""

    def __init__(self) -> None:
        self.mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        self.count = 0

    def frames(self, n: int) -> list[bytes]:
        out = []
        for _ in range(n):
            x, y, z, r = phase_sticks(self.count % K)
            msg = self.mav.manual_control_encode(1, x, y, z, r, self.count & 0xFFFF)
            out.append(msg.pack(self.mav))
            self.mav.seq = (self.mav.seq + 1) & 0xFF
            self.count += 1
        return out


def rc_payloads(sock: socket.socket) -> list[tuple[int, bytes]]:
    """(receive time ns, payload) of every RC_CHANNELS_OVERRIDE waiting on `sock`."""
    out = []
    while True:
        try:
            data = sock.recv(2048)
        except BlockingIOError:
            return out
        t_ns = time.perf_counter_ns()
        if (len(data) > 10 and data[0] == 0xFD and data[7] == RC_OVERRIDE_ID
                and data[8] == 0 and data[9] == 0):
            out.append((t_ns, data[10 : 10 + data[1]]))


def drain(*socks: socket.socket) -> None:
    for sock in socks:
        while True:
            try:
                sock.recv(65535)
            except BlockingIOError:
                break


def calibrate(target: Target, ground: Ground) -> None:
    """Send each phase once; the first new payload answering it is that phase's signature."""
    time.sleep(0.2)
    ignore = {p for _, p in rc_payloads(target.ap)}  # neutral refreshes before any input
    ground.count += -ground.count % K  # start at phase 0
    for k, frame in enumerate(ground.frames(K)):
        target.gcs.send(frame)
        deadline = time.monotonic() + 1.0
        while k not in target.table.values():
            if time.monotonic() > deadline:
                raise RuntimeError(f"{target.name}: no distinct answer for phase {k}")
            select.select([target.ap], [], [], 0.05)
            for _, payload in rc_payloads(target.ap):
                if payload not in ignore and payload not in target.table:
                    target.table[payload] = k
        time.sleep(0.01)
    drain(target.ap, target.gcs)


def run_segment(target: Target, others: list[socket.socket], ground: Ground, rate_hz: float,
                measure_s: float, rx_port: int | None = None) -> Segment:
    """Send at `rate_hz` for warm-up + `measure_s`, match answers; only the measure part counts."""
    n_warm = round(rate_hz * WARMUP_S)
    n = n_warm + round(rate_hz * measure_s)
    ground.count += -ground.count % K
    frames = ground.frames(n)
    send_ns = np.zeros(n, dtype=np.int64)
    recv_ns = np.zeros(n, dtype=np.int64)
    nxt, last_k = 0, -1  # first input not yet matched, phase of the last match
    repeats = unknown = rx_frames = 0
    rx_max = 0
    next_rx_sample = 0
    period_ns = round(1e9 / rate_hz)
    ap, gcs, table = target.ap, target.gcs, target.table
    watch = [ap, gcs, *others]
    drain(*watch)  # nothing left over from an earlier segment may be matched
    cpu0 = cpu1 = wall0 = wall1 = 0
    t0 = time.perf_counter_ns() + 5_000_000
    end_ns = t0 + n * period_ns + round(TAIL_S * 1e9)
    i = 0
    while True:
        now = time.perf_counter_ns()
        if i < n and now >= t0 + i * period_ns:
            if i == n_warm:
                cpu0, wall0 = cpu_ns(target.pid), time.perf_counter_ns()
            send_ns[i] = time.perf_counter_ns()
            gcs.send(frames[i])
            i += 1
            if i == n:
                cpu1, wall1 = cpu_ns(target.pid), time.perf_counter_ns()
            if rx_port is not None and now >= next_rx_sample:
                next_rx_sample = now + 100_000_000
                rx_max = max(rx_max, udp_socket_info(rx_port)[0])
            continue
        if i >= n and now >= end_ns:
            break
        wake_ns = t0 + i * period_ns if i < n else end_ns
        readable, _, _ = select.select(watch, [], [], max(wake_ns - now, 0) / 1e9)
        for sock in readable:
            if sock is not ap:
                drain(sock)
                continue
            for t_ns, payload in rc_payloads(ap):
                if wall0 and (not wall1 or t_ns <= wall1):
                    rx_frames += 1
                k = table.get(payload)
                if k is None:
                    unknown += 1
                    continue
                s = nxt + (k - nxt) % K
                if k == last_k or s >= i:
                    repeats += 1
                else:
                    recv_ns[s], nxt, last_k = t_ns, s + 1, k
    got = recv_ns[n_warm:] > 0
    lat = (recv_ns[n_warm:][got] - send_ns[n_warm:][got]) / 1000.0
    return Segment(lat, n - n_warm, int((~got).sum()), repeats, unknown,
                   (cpu1 - cpu0) / 1e9, (wall1 - wall0) / 1e9, n, rx_max, rx_frames)


def idle_rate(target: Target, seconds: float) -> dict[str, float]:
    """Frames per second the target sends with no input at all (the daemon's refresh alone)."""
    drain(target.ap)
    t0 = time.perf_counter_ns()
    end = t0 + round(seconds * 1e9)
    times: list[int] = []
    while (now := time.perf_counter_ns()) < end:
        select.select([target.ap], [], [], (end - now) / 1e9)
        times += [t for t, _ in rc_payloads(target.ap)]
    if len(times) < 2:
        return {"hz": 0.0, "seconds": seconds, "max_gap_ms": float("nan")}
    gaps = np.diff(np.asarray(times)) / 1e6
    return {"hz": (len(times) - 1) / ((times[-1] - times[0]) / 1e9), "seconds": seconds,
            "max_gap_ms": float(gaps.max())}


def stats(lat_us: np.ndarray) -> dict[str, float]:
    if lat_us.size == 0:
        nan = float("nan")
        return {"p50_us": nan, "p95_us": nan, "p99_us": nan, "max_us": nan}
    p50, p95, p99 = np.percentile(lat_us, [50, 95, 99])
    return {"p50_us": float(p50), "p95_us": float(p95), "p99_us": float(p99),
            "max_us": float(lat_us.max())}


def pooled(segments: list[Segment]) -> dict[str, Any]:
    lat = np.concatenate([s.latency_us for s in segments])
    cpu_s = sum(s.cpu_s for s in segments)
    wall_s = sum(s.wall_s for s in segments)
    return {
        **stats(lat),
        "samples": int(lat.size),
        "sent": sum(s.sent for s in segments),
        "lost": sum(s.lost for s in segments),
        "repeats": sum(s.repeats for s in segments),
        "unknown": sum(s.unknown for s in segments),
        "cpu_pct_of_one_core": 100.0 * cpu_s / wall_s if wall_s else float("nan"),
        "out_hz": sum(s.frames for s in segments) / wall_s if wall_s else float("nan"),
        "per_segment_p50_us": [stats(s.latency_us)["p50_us"] for s in segments],
        "per_segment_p99_us": [stats(s.latency_us)["p99_us"] for s in segments],
    }
