"""A flight whose every thruster command says which of the pilot's frames it came from.

`LevelPilot` streams MANUAL_CONTROL at 50 Hz (and a HEARTBEAT a second, which shares its
sequence counter as a real ground station's does); frame i's forward stick is
``LEVELS[i % 17]``, 17 levels 100 apart, none of them centred (17, not 16: a 300 ms fade loses
15 frames, and with a period of 16 the first frame through would carry the level of the last
one before the fade, so it would read as the refresh). `calibrate` learns the PWMs the
daemon commands for each level over a clean link. `read_flight` turns the outputs the autopilot
peer recorded into commands: an output whose level differs from the one before is a new
command, and it came from the latest frame of that level sent before it (the levels repeat
every 340 ms, far more than any delay tried), so its frame index is known. Then:

* older after newer: a command from a frame older than one already applied;
* first-output latency: from the frame's send to the first output carrying it;
* neutral outputs and when they start.

Everything is stamped with `time.monotonic()` in this process: the pilot's sends and the
autopilot peer's receipts share one clock.
"""

from __future__ import annotations

import bisect
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from tests.support.harness import NEUTRAL_PWM, OutputRecorder
from tests.support.procs import MavPeer

__all__ = ["LEVELS", "Flight", "LevelPilot", "calibrate", "read_flight"]

LEVELS = tuple(-850 + 100 * k for k in range(17))  # -850 .. 750, never 0
RATE_HZ = 50.0


@dataclass
class LevelPilot:
    """The ground station (through the impairment proxy when `peer.remote` is the proxy)."""

    peer: MavPeer
    sent_s: list[float] = field(default_factory=list)  # frame i's send time
    fixed_level: int | None = None  # every frame at this level (calibration)
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None

    def __enter__(self) -> LevelPilot:
        self._thread = threading.Thread(target=self._run, name="level-pilot", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stop(self) -> float:
        """Stop sending; returns when the last frame was sent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
        return self.sent_s[-1] if self.sent_s else float("nan")

    def _run(self) -> None:
        period_s = 1.0 / RATE_HZ
        next_s = time.monotonic()
        next_beat_s = next_s
        while not self._stop.is_set():
            i = len(self.sent_s)
            x = self.fixed_level if self.fixed_level is not None else LEVELS[i % len(LEVELS)]
            # the time before the send: the recorder stamps an output with the kernel's
            # receive time, which may come before this thread runs again
            sent_s = time.monotonic()
            self.peer.send(self.peer.mav.manual_control_encode(1, x, 0, 500, 0, 0))
            self.sent_s.append(sent_s)
            if sent_s >= next_beat_s:
                next_beat_s += 1.0
                self.peer.send(self.peer.mav.heartbeat_encode(6, 8, 0, 0, 4))
            next_s += period_s
            self._stop.wait(max(0.0, next_s - time.monotonic()))


def calibrate(peer: MavPeer, out: OutputRecorder) -> dict[tuple[int, ...], int]:
    """PWM tuple → level index, each level held 150 ms over the (clean) link."""
    table: dict[tuple[int, ...], int] = {}
    for k, level in enumerate(LEVELS):
        with LevelPilot(peer, fixed_level=level):
            time.sleep(0.15)
            t = time.monotonic()
        samples = out.between(t - 0.05, t)
        assert samples, f"no output while level {level} was held"
        pwm = samples[-1][1]
        assert pwm != NEUTRAL_PWM and pwm not in table, f"level {level}: {pwm} not distinct"
        table[pwm] = k
    return table


@dataclass
class Flight:
    """What the thrusters did in a window."""

    commands: list[tuple[float, int]]  # (output time, frame index) of each new command
    older_after_newer: int
    latency_s: np.ndarray  # first-output latency of each command
    neutral_s: list[float]  # times of neutral outputs
    unknown: int  # outputs neither neutral nor a calibrated level
    outputs: int

    def percentile_ms(self, q: float) -> float:
        return float(np.percentile(self.latency_s, q) * 1e3) if self.latency_s.size else 0.0


def read_flight(out: OutputRecorder, table: dict[tuple[int, ...], int], sent_s: list[float],
                t0: float, t1: float, window_s: float = 0.3) -> Flight:
    """The commands the autopilot peer received in [t0, t1] (see the module docstring)."""
    n = len(LEVELS)
    commands: list[tuple[float, int]] = []
    neutral: list[float] = []
    unknown = 0
    last_level: int | None = None
    samples = out.between(t0, t1)
    for t, pwm in samples:
        if pwm == NEUTRAL_PWM:
            neutral.append(t)
            last_level = None
            continue
        k = table.get(pwm)
        if k is None:
            unknown += 1
            continue
        if k == last_level:
            continue  # the refresh: the command in force again
        last_level = k
        # the latest frame of level k sent before t
        i = bisect.bisect_right(sent_s, t) - 1
        i -= (i - k) % n
        if i < 0 or t - sent_s[i] > window_s:
            unknown += 1
            continue
        commands.append((t, i))
    newest, older, latency = -1, 0, []
    for t, i in commands:
        if i < newest:
            older += 1
        elif i > newest:
            latency.append(t - sent_s[i])
            newest = i
    return Flight(commands, older, np.array(latency), neutral, unknown, len(samples))
