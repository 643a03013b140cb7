"""Latency per stick change for bench/e2e.py: what a pilot meets, whatever the relay coalesces.

The ground station streams MANUAL_CONTROL at a fixed rate and holds the stick at one of
`POSITIONS` for a random 120–220 ms, then moves it to another one (never the one it held or
the one before), optionally with a joystick's noise of a few counts on every axis. A change's
latency is the time from the first frame of the new position to the first thruster command
that carries it: the received RC_CHANNELS_OVERRIDE is decoded (channels 9..14) and taken for
the position whose calibrated PWMs are nearest, within `CLASSIFY_US`. Repeats, refreshes,
superseded or coalesced inputs move no figure: only the first command on the new position
counts, so a relay that paces, coalesces or drops inputs is measured as the pilot feels it.

`schedule` and `change_latencies` are pure (tested in tests/bench); `run_segment` does the
sending and receiving, `stats` and `pooled` summarise.
"""

from __future__ import annotations

import random
import select
import socket
import struct
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from bench.e2e_host import cpu_ns, udp_socket_info

#: (x, y, z, r) stick positions: far apart in every relay's PWMs, never neutral
POSITIONS: tuple[tuple[int, int, int, int], ...] = (
    (600, 0, 500, 0), (-600, 0, 500, 0), (300, 0, 500, 400),
    (-300, 0, 500, -400), (0, 500, 500, 200), (450, -450, 500, -200),
)
DWELL_S = (0.120, 0.220)  # how long the stick stays at a position (uniform)
CLASSIFY_US = 25  # a command within this many µs of a position's PWMs (every channel) carries it
WARMUP_S = 1.0
TAIL_S = 0.3
RC_OVERRIDE_ID = 70
_RC = struct.Struct("<8HBB10H")  # RC_CHANNELS_OVERRIDE's wire order: chan1..8, ids, chan9..18


@dataclass(frozen=True)
class Schedule:
    """The position of every frame, and where the stick changed."""

    position: list[int]  # per frame: index into POSITIONS
    changes: list[int]  # frame index of the first frame of each new position (frame 0 too)


def schedule(n_frames: int, rate_hz: float, rng: random.Random) -> Schedule:
    """Positions for `n_frames` frames at `rate_hz`, the stick moved every DWELL_S (random)."""
    period_s = 1.0 / rate_hz
    position: list[int] = []
    changes: list[int] = []
    current, previous = rng.randrange(len(POSITIONS)), -1
    next_change_s = 0.0
    for i in range(n_frames):
        if i * period_s >= next_change_s:
            if changes:
                choices = [p for p in range(len(POSITIONS)) if p not in (current, previous)]
                previous, current = current, rng.choice(choices)
            changes.append(i)
            next_change_s = i * period_s + rng.uniform(*DWELL_S)
        position.append(current)
    return Schedule(position, changes)


class Ground:
    """MANUAL_CONTROL frames, pre-encoded so the sender does the same tiny work for everyone."""

    def __init__(self, seed: int = 1, noise: int = 0) -> None:
        self.mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        self.rng = random.Random(seed)
        self.noise = noise  # ± counts on every axis (a joystick at rest is never exact)

    def frame(self, sticks: Sequence[int]) -> bytes:
        n = self.noise
        x, y, z, r = (v + self.rng.randint(-n, n) for v in sticks) if n else sticks
        msg = self.mav.manual_control_encode(1, x, y, z, r, 0)
        data: bytes = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return data

    def frames(self, plan: Schedule) -> list[bytes]:
        return [self.frame(POSITIONS[p]) for p in plan.position]


def thruster_pwms(payload: bytes) -> tuple[int, ...] | None:
    """Channels 9..14 of an RC_CHANNELS_OVERRIDE payload (MAVLink 2 trims trailing zeros)."""
    if len(payload) > _RC.size:
        return None
    return _RC.unpack(payload + bytes(_RC.size - len(payload)))[10:16]


def classify(pwms: Sequence[int], table: Sequence[Sequence[int]]) -> int | None:
    """Index of the position whose PWMs are within CLASSIFY_US of `pwms` on every channel."""
    for k, ref in enumerate(table):
        if max(abs(a - b) for a, b in zip(pwms, ref, strict=True)) <= CLASSIFY_US:
            return k
    return None


def change_latencies(plan: Schedule, send_ns: Sequence[int],
                     outputs: Sequence[tuple[int, int | None]], first_change: int,
                     last_frame: int) -> tuple[list[float], int, list[int]]:
    """(latency µs of each change answered, changes never answered, send ns of the first frame
    of each change answered) for the changes whose first
    frame is in [first_change frame, last_frame): `outputs` is (receive ns, position or None)
    in arrival order. Only the first output on a change's position after that change's first
    frame was sent counts; outputs of any other position are in flight or repeats."""
    changes = [c for c in plan.changes if first_change <= c < last_frame]
    lat: list[float] = []
    at_ns: list[int] = []
    missed = 0
    j = 0
    for n, c in enumerate(changes):
        t_change, pos = send_ns[c], plan.position[c]
        t_next = send_ns[changes[n + 1]] if n + 1 < len(changes) else None
        while j < len(outputs) and outputs[j][0] < t_change:
            j += 1
        k = j
        found = None
        while k < len(outputs) and (t_next is None or outputs[k][0] < t_next):
            if outputs[k][1] == pos:
                found = outputs[k][0]
                break
            k += 1
        if found is None:
            missed += 1
        else:
            lat.append((found - t_change) / 1000.0)
            at_ns.append(t_change)
    return lat, missed, at_ns


@dataclass
class Target:
    """One relay under test, with its own ground-station and autopilot sockets."""

    name: str
    pid: int
    gcs: socket.socket  # connected to the target's MANUAL_CONTROL port
    ap: socket.socket  # where the target sends thruster commands
    table: list[tuple[int, ...]] = field(default_factory=list)  # PWMs per position


@dataclass
class Segment:
    """What one run of inputs at one rate gave."""

    latency_us: np.ndarray
    changes: int
    missed: int
    sent: int
    frames: int  # commands received in the measured window (all of them)
    unknown: int  # commands carrying no position (neutral, or a bug)
    cpu_s: float
    wall_s: float
    sent_total: int  # with the warm-up
    rx_queue_max_b: int = 0
    change_ns: list[int] = field(default_factory=list)  # first frame of each change answered


def rc_payloads(sock: socket.socket) -> list[tuple[int, bytes]]:
    """(receive time ns, payload) of every RC_CHANNELS_OVERRIDE waiting on `sock`."""
    out: list[tuple[int, bytes]] = []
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
    """The PWMs the target answers each position with (sent noiseless, a few times)."""
    noise, ground.noise = ground.noise, 0
    table: list[tuple[int, ...]] = []
    try:
        for sticks in POSITIONS:
            drain(target.ap)
            deadline = time.monotonic() + 2.0
            answer: tuple[int, ...] | None = None
            while answer is None or answer in table:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"{target.name}: no distinct answer for {sticks}")
                target.gcs.send(ground.frame(sticks))
                time.sleep(0.03)
                got = [thruster_pwms(p) for _, p in rc_payloads(target.ap)]
                answer = got[-1] if got else None
            table.append(answer)
    finally:
        ground.noise = noise
    target.table = table
    drain(target.ap, target.gcs)


def run_segment(target: Target, others: list[socket.socket], ground: Ground, rate_hz: float,
                measure_s: float, rx_port: int | None = None) -> Segment:
    """Stream at `rate_hz` for warm-up + `measure_s` with the stick moving; only the changes
    of the measured part count."""
    n_warm = round(rate_hz * WARMUP_S)
    n = n_warm + round(rate_hz * measure_s)
    plan = schedule(n, rate_hz, ground.rng)
    frames = ground.frames(plan)
    send_ns = [0] * n
    received: list[tuple[int, bytes]] = []
    rx_max = next_rx_sample = 0
    period_ns = round(1e9 / rate_hz)
    ap, gcs = target.ap, target.gcs
    watch = [ap, gcs, *others]
    drain(*watch)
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
            if sock is ap:
                received += rc_payloads(ap)
            else:
                drain(sock)
    outputs: list[tuple[int, int | None]] = []
    frames_in = unknown = 0
    for t_ns, payload in received:
        pwms = thruster_pwms(payload)
        pos = None if pwms is None else classify(pwms, target.table)
        outputs.append((t_ns, pos))
        if wall0 <= t_ns <= wall1:
            frames_in += 1
            unknown += pos is None
    lat, missed, at_ns = change_latencies(plan, send_ns, outputs, n_warm, n)
    n_changes = len(lat) + missed
    return Segment(np.asarray(lat), n_changes, missed, n - n_warm, frames_in, unknown,
                   (cpu1 - cpu0) / 1e9, (wall1 - wall0) / 1e9, n, rx_max, at_ns)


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


PERCENTILES = (50, 90, 99)


def stats(lat_us: np.ndarray) -> dict[str, float]:
    """p50, p90, p99 and max of latencies in µs (NaN when there are none)."""
    if lat_us.size == 0:
        nan = float("nan")
        return {"p50_us": nan, "p90_us": nan, "p99_us": nan, "max_us": nan}
    p50, p90, p99 = np.percentile(lat_us, PERCENTILES)
    return {"p50_us": float(p50), "p90_us": float(p90), "p99_us": float(p99),
            "max_us": float(lat_us.max())}


def pooled(segments: list[Segment]) -> dict[str, Any]:
    """One target's segments at one rate, together."""
    lat = np.concatenate([s.latency_us for s in segments])
    cpu_s = sum(s.cpu_s for s in segments)
    wall_s = sum(s.wall_s for s in segments)
    return {
        **stats(lat),
        "changes": sum(s.changes for s in segments),
        "missed": sum(s.missed for s in segments),
        "inputs_sent": sum(s.sent for s in segments),
        "unknown_frames": sum(s.unknown for s in segments),
        "cpu_pct_of_one_core": 100.0 * cpu_s / wall_s if wall_s else float("nan"),
        "out_hz": sum(s.frames for s in segments) / wall_s if wall_s else float("nan"),
        "per_segment_p50_us": [stats(s.latency_us)["p50_us"] for s in segments],
        "per_segment_max_us": [stats(s.latency_us)["max_us"] for s in segments],
    }
