"""The daemon's pilot-input failsafe on simulated time: neutral once the input is FS_TIMEOUT old,
said to the ground station, held while no input comes, thrust again with the next input.

The daemon in this process on a virtual-time loop (`tests.support.sim_daemon`): the moment the
thrusters go neutral is measured on the daemon's own clock, so it is checked to an output
period after the timeout, not within a quarter second of slack for this machine's scheduling
(as it was against the real process in tests/integration/test_daemon_safety.py, which keeps
the stop signals, arming and filtering of the process).
"""

from __future__ import annotations

from typing import Any

from tests.support.procs import manual_control
from tests.support.sim_daemon import SimDaemon

ARMED: dict[str, Any] = {"arming": {"start_armed": True}}
EXACT_S = 1e-6


def _thrusting(m: Any) -> bool:
    return bool(m.chan1_raw != 1500)


def _neutral(m: Any) -> bool:
    return all(getattr(m, f"chan{i}_raw") == 1500 for i in range(1, 7))


def test_failsafe_neutral_then_resume(sim: SimDaemon) -> None:
    timeout_s, rate_hz = 0.5, 50.0
    sim.start({**ARMED, "failsafe": {"timeout_s": timeout_s}, "output": {"rate_hz": rate_hz}})
    gcs = sim.gcs()
    autopilot = sim.autopilot
    for _ in range(10):
        manual_control(gcs, x=600)
        last_input_s = sim.now()
        sim.run_for(0.05)
    assert autopilot.recv("RC_CHANNELS_OVERRIDE", 2.0, _thrusting) is not None
    autopilot.drain()
    neutral = autopilot.recv("RC_CHANNELS_OVERRIDE", 5.0, _neutral)
    assert neutral is not None
    went_neutral_s = next(t for t, pwm in autopilot.outputs.samples
                          if t > last_input_s and pwm == (1500,) * 6)
    # not before the timeout, and at the latest with the next output period after it
    assert timeout_s < went_neutral_s - last_input_s <= timeout_s + 1 / rate_hz + EXACT_S
    # thrust until then: the refresh repeated the pilot's command
    before = autopilot.outputs.between(last_input_s, went_neutral_s - EXACT_S)
    assert before and all(pwm[0] != 1500 for _, pwm in before)
    text = gcs.recv("STATUSTEXT", 3.0, lambda m: "lost" in m.text)
    assert text is not None and "Pilot input lost" in text.text
    # it stays neutral while no input comes
    later = autopilot.collect(0.3, "RC_CHANNELS_OVERRIDE")
    assert len(later) >= 0.3 * rate_hz - 1 and all(_neutral(m) for m in later)
    status = sim.wait_status(lambda s: s["failsafe"] and s["daemon"]["failsafe_events"] == 1)
    assert status["command"]["pwm_us"] == [1500] * 6
    # thrust resumes with the next input, at once
    manual_control(gcs, x=600)
    resumed_s = sim.now()
    assert autopilot.recv("RC_CHANNELS_OVERRIDE", 2.0, _thrusting) is not None
    assert autopilot.outputs.samples[-1][0] - resumed_s < EXACT_S
