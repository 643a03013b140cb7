"""Output pacing of the daemon on simulated time: refresh on deadlines, new input at once, a
frame budget.

The daemon in this process on a virtual-time loop (`tests.support.sim_daemon`), against the
ArduSub stand-in on the same loop: every frame is dated by its arrival on the daemon's own
clock, so the rates below are the pacer's, exact, not a loaded machine's scheduling (these ran
as real processes with wall-clock windows in tests/integration, ±10 %).

* Idle (no input), `OUT_RATE_HZ` 50 gives 50 frames per second, every frame 20 ms after the
  one before: the refresh follows deadlines, it does not drift by the wake-up latency of each
  sleep.
* A 50 Hz pilot gives one frame per pilot frame, each answered at once: the pilot sets the
  pace, the refresh only fills gaps (not one frame per input plus the refresh).
* 1,000 inputs per second become `OUT_MAX_HZ` (75) frames per second, and the last one carries
  the last input.
"""

from __future__ import annotations

import itertools
from typing import Any

import pytest

from tests.support.procs import expected_allocation
from tests.support.sim_daemon import SimDaemon

ARMED: dict[str, Any] = {"arming": {"start_armed": True}, "output": {"rate_hz": 50.0}}
PERIOD_S = 1.0 / 50.0
OUT_MAX_HZ = 75.0  # the default
EXACT_S = 1e-6  # simulated time: a deadline is met to float rounding


def _rate_hz(samples: list[tuple[float, tuple[int, ...]]]) -> float:
    """Frames per second between the first and the last sample."""
    return (len(samples) - 1) / (samples[-1][0] - samples[0][0])


def _gaps_s(samples: list[tuple[float, tuple[int, ...]]]) -> list[float]:
    return [b[0] - a[0] for a, b in itertools.pairwise(samples)]


def test_idle_refresh_holds_its_rate(sim: SimDaemon) -> None:
    sim.start(ARMED)
    sim.run_for(0.5)
    t0 = sim.now()
    sim.run_for(4.0)
    samples = sim.autopilot.outputs.between(t0, sim.now())
    assert len(samples) == pytest.approx(4.0 / PERIOD_S, abs=1)
    assert _rate_hz(samples) == pytest.approx(50.0, abs=0.01)
    # on deadlines: every frame one period after the one before, no drift, no extra frame
    assert all(abs(gap - PERIOD_S) < EXACT_S for gap in _gaps_s(samples)), _gaps_s(samples)
    assert all(pwm == (1500,) * 6 for _, pwm in samples)  # no pilot: neutral


def test_pilot_at_the_refresh_rate_is_not_doubled(sim: SimDaemon) -> None:
    sim.start(ARMED)
    assert sim.vehicle is not None
    thrust = tuple(int(p) for p in expected_allocation(sim.vehicle, [60.0, 0, 0, 0, 0, 0]).pwm_us)
    gcs = sim.gcs(hello=False)
    with sim.pilot(gcs, rate_hz=50.0, x=600) as pilot:
        sim.wait_status(lambda s: not s["failsafe"])
        sim.run_for(0.5)
        t0, sent0 = sim.now(), pilot.sent
        sim.run_for(3.0)
        t1, sent1 = sim.now(), pilot.sent
    samples = sim.autopilot.outputs.between(t0, t1)
    assert sent1 - sent0 == pytest.approx(3.0 * 50.0, abs=1)
    assert all(pwm == thrust for _, pwm in samples)
    # one frame per pilot frame: none held back, no refresh in between
    assert abs(len(samples) - (sent1 - sent0)) <= 1
    assert max(_gaps_s(samples)) < PERIOD_S + EXACT_S
    assert sim.autopilot.outputs.max_gap_s(t0, t1) < PERIOD_S + EXACT_S


def test_fast_input_is_capped_and_the_last_input_wins(sim: SimDaemon) -> None:
    sim.start(ARMED)
    assert sim.vehicle is not None
    last = tuple(int(p) for p in expected_allocation(sim.vehicle, [-30.0, 0, 0, 0, 0, 0]).pwm_us)
    gcs = sim.gcs(hello=False)
    sent = [0]

    def one_frame() -> None:
        x = 300 + (sent[0] % 400)  # each frame a new command
        gcs.send(gcs.mav.manual_control_encode(1, x, 0, 500, 0, 0))
        sent[0] += 1

    t0 = sim.now()
    with sim.every(0.001, one_frame):  # 1,000 inputs per second of simulated time
        sim.run_for(1.0)
    gcs.send(gcs.mav.manual_control_encode(1, -300, 0, 500, 0, 0))
    t1 = sim.now()
    sim.run_for(0.3)
    samples = sim.autopilot.outputs.between(t0, t1)
    after = sim.autopilot.outputs.between(t1, t1 + 0.3)
    assert sent[0] == pytest.approx(1000, abs=1)
    # the budget: OUT_MAX_HZ frames per second plus the burst it starts with, and no fewer
    assert OUT_MAX_HZ - 1 <= len(samples) <= OUT_MAX_HZ + 3 + 1
    # the last input goes out with the next token at the latest, and stays
    assert after and after[0][1] == last and after[0][0] - t1 <= 1.0 / OUT_MAX_HZ + EXACT_S
    assert all(pwm == last for _, pwm in after)
