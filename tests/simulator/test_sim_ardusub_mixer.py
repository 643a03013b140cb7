"""ArduSub's own mixer and joystick handling, over UDP: MANUAL_CONTROL → Motor1..6 outputs.

The expected PWMs are the ones measured on ArduPilot's ArduSub SITL (VECTORED frame, MANUAL,
default parameters; ardusub-companion.md §3), not computed here.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge import do_set_servo
from simulator.ardusub import (
    ArduSubMode,
    ButtonFunction,
    PilotInputs,
    ardusub_param_specs,
    mix_motors,
)
from simulator.ardusub.joystick import float32
from simulator.ardusub.mixer import _FACTORS, _thrusts
from simulator.base.params import ParamStore
from tests.simulator.sim_helpers import GcsPeer, servo_values, text_of


def manual(peer: GcsPeer, x: int = 0, y: int = 0, z: int = 500, r: int = 0,
           buttons: int = 0, target: int = 1) -> None:
    peer.send(mavlink2.MAVLink_manual_control_message(target, x, y, z, r, buttons))


async def outputs_after(peer: GcsPeer, **sticks: int) -> list[int]:
    manual(peer, **sticks)
    return servo_values(await peer.wait_for("SERVO_OUTPUT_RAW"))[:6]


async def tick(peer: GcsPeer, periods: int) -> Any:
    """Let ``periods`` lockstep periods pass without pilot input: DO_SET_SERVO on output 9
    (Disabled by default) is accepted and advances the simulation; the last SERVO_OUTPUT_RAW."""
    msg = None
    for _ in range(periods):
        peer.send(do_set_servo(1, 1, 9, 1000))
        msg = await peer.wait_for("SERVO_OUTPUT_RAW")
    return msg


@pytest.mark.parametrize(
    ("sticks", "measured"),
    [
        ({"x": 600}, [1380, 1380, 1620, 1620, 1500, 1500]),  # forward
        ({"r": 600}, [1620, 1380, 1380, 1620, 1500, 1500]),  # yaw right
        ({"z": 1000}, [1500, 1500, 1500, 1500, 1300, 1300]),  # up
        ({}, [1500] * 6),  # sticks centred
    ],
)
async def test_manual_control_mixes_as_ardusub_measured(
    start_sim: Any, sticks: dict[str, int], measured: list[int]
) -> None:
    sim, peer = await start_sim(lockstep=True)
    assert await outputs_after(peer, **sticks) == measured
    assert sim.counters.manual_controls == 1 and sim.counters.lockstep_steps == 1


def test_mixer_alone_gives_the_measured_outputs() -> None:
    store = ParamStore(ardusub_param_specs())
    p = store.in_force
    assert mix_motors(PilotInputs(forward=0.3), p, 1) == [1380, 1380, 1620, 1620, 1500, 1500]
    assert mix_motors(PilotInputs(yaw=0.3), p, 1) == [1620, 1380, 1380, 1620, 1500, 1500]
    assert mix_motors(PilotInputs(throttle=0.5), p, 1) == [1500, 1500, 1500, 1500, 1300, 1300]
    assert mix_motors(None, p, 1) == [1500] * 6  # disarmed
    # full forward and full up: the forward-vertical decoupling limits the "rear" pair
    full = mix_motors(PilotInputs(forward=1.0, throttle=0.5), p, 1)
    assert full[:4] == [1100, 1100, 1700, 1700] and full[4:] == [1300, 1300]
    store.set("MOT_3_DIRECTION", -1)
    assert mix_motors(PilotInputs(forward=0.3), p, 1)[2] == 1380  # reversed motor


@given(st.floats(allow_nan=False, width=64))
def test_float32_rounds_as_numpy_float32(value: float) -> None:
    with np.errstate(over="ignore"):
        expected = float(np.float32(value))
    assert float32(value) == expected
    assert math.copysign(1.0, float32(value)) == math.copysign(1.0, expected)


def _oracle_mix(inputs: PilotInputs, store: ParamStore,
                frame: int) -> tuple[list[float], list[int]]:
    """The mix in numpy.float32 arithmetic (each operation rounded as the C++ does): each
    motor's output in [-1, 1] and its PWM."""
    f32 = np.float32
    p = store.in_force
    sticks = [f32(inputs.roll), f32(inputs.pitch),
              f32(inputs.yaw * (p("ACRO_YAW_P") / 4.5)), f32(inputs.throttle),
              f32(inputs.forward), f32(inputs.lateral)]
    roll, pitch, yaw, throttle, forward, lateral = sticks
    factors = [[f32(f) for f in row] for row in _FACTORS[frame]]
    if frame == 1:
        limit = max(f32(0.0), f32(1.0) - f32(p("MOT_FV_CPLNG_K")) * abs(f32(inputs.throttle)))
        thrust = []
        for i, f in enumerate(factors):
            fwd = forward
            if i < 4 and fwd != 0 and (fwd < 0) == (i < 2):  # the "rear" pair of the travel
                fwd = min(max(fwd, -limit), limit)
            thrust.append((roll * f[0] + pitch * f[1] + yaw * f[2])
                          + (throttle * f[3] + fwd * f[4] + lateral * f[5]))
    else:
        rpt = [roll * f[0] + pitch * f[1] + throttle * f[3] for f in factors]
        yfl = [yaw * f[2] + forward * f[4] + lateral * f[5] for f in factors]
        rpt_max = max([f32(1.0), *(abs(v) for v in rpt)])
        yfl_max = max([f32(1.0), *(abs(v) for v in yfl)])
        thrust = [a / rpt_max + b / yfl_max for a, b in zip(rpt, yfl, strict=True)]
    pwm_min, pwm_max = int(p("MOT_PWM_MIN")), int(p("MOT_PWM_MAX"))
    outputs, pwms = [], []
    for i, value in enumerate(thrust):
        v = min(max(f32(p(f"MOT_{i + 1}_DIRECTION")) * value, f32(-1.0)), f32(1.0))
        span = f32(pwm_max - 1500 if v > 0 else 1500 - pwm_min)
        outputs.append(float(v))
        pwms.append(min(max(int(f32(1500) + v * span), pwm_min), pwm_max))
    return outputs, pwms


_STICK = st.floats(-1.2, 1.2) | st.sampled_from([0.0, -0.0, 1.0, -1.0, 1e-50, -1e-50])


@settings(max_examples=300, deadline=None)
@given(sticks=st.tuples(*[_STICK] * 6), frame=st.sampled_from([1, 2]),
       acro_yaw_p=st.floats(0.0, 10.0), coupling_k=st.floats(0.0, 2.0),
       pwm_min=st.integers(1000, 1499), pwm_max=st.integers(1501, 2000),
       directions=st.lists(st.sampled_from([1, -1, 0, 3]), min_size=8, max_size=8))
def test_mixer_rounds_every_operation_to_float32(
        sticks: tuple[float, ...], frame: int, acro_yaw_p: float, coupling_k: float,
        pwm_min: int, pwm_max: int, directions: list[int]) -> None:
    store = ParamStore(ardusub_param_specs())
    for name, value in [("ACRO_YAW_P", acro_yaw_p), ("MOT_FV_CPLNG_K", coupling_k),
                        ("MOT_PWM_MIN", pwm_min), ("MOT_PWM_MAX", pwm_max)]:
        store.set(name, value)
    for k, direction in enumerate(directions, start=1):
        store.set(f"MOT_{k}_DIRECTION", direction)
    inputs = PilotInputs(*sticks)
    outputs, pwms = _oracle_mix(inputs, store, frame)
    n = len(outputs)
    assert _thrusts(inputs, frame, store.in_force("ACRO_YAW_P"), coupling_k if frame == 1 else 0.0,
                    [float(d) for d in directions[:n]]) == outputs
    assert mix_motors(inputs, store.in_force, frame) == pwms


async def test_disarmed_motors_sit_at_neutral(start_sim: Any) -> None:
    _, peer = await start_sim(lockstep=True, start_armed=False)
    assert await outputs_after(peer, x=600) == [1500] * 6


@pytest.mark.parametrize(("system", "target"), [(1, 1), (254, 1), (255, 2), (255, 0)])
async def test_manual_control_only_from_the_gcs_and_for_us(
    start_sim: Any, peer_for: Any, system: int, target: int
) -> None:
    sim, peer = await start_sim(lockstep=True)
    other = peer_for(sim, system)
    manual(other, x=600, target=target)
    manual(peer, x=0)  # the real GCS, centred: the first output after it must be neutral
    assert servo_values(await peer.wait_for("SERVO_OUTPUT_RAW"))[:6] == [1500] * 6
    assert sim.ardusub.counters.manual_refused == 1
    assert sim.counters.manual_controls == 1 and sim.counters.lockstep_steps == 1


async def test_pilot_input_failsafe_neutralises_and_disarms(start_sim: Any) -> None:
    sim, peer = await start_sim(lockstep=True, params={"FS_PILOT_TIMEOUT": 0.5})
    assert (await outputs_after(peer, x=600))[0] == 1380  # t = 1 period (40 ms)
    still = await tick(peer, 10)  # 0.44 s: within the timeout
    assert still.servo1_raw == 1380 and sim.ardusub.armed
    stopped = await tick(peer, 2)  # 0.52 s
    assert stopped.servo1_raw == 1500
    lost = [m for m in peer.received if m.get_type() == "STATUSTEXT"
            and text_of(m) == "Lost manual control"]
    assert len(lost) == 1 and lost[0].severity == mavlink2.MAV_SEVERITY_CRITICAL
    assert not sim.ardusub.armed  # FS_PILOT_INPUT 2 (the default): disarm
    await tick(peer, 5)
    assert sim.ardusub.counters.pilot_failsafes == 1  # once per loss


async def test_warn_only_failsafe_keeps_armed_and_centres_the_sticks(start_sim: Any) -> None:
    sim, peer = await start_sim(lockstep=True, params={
        "FS_PILOT_TIMEOUT": 0.3, "FS_PILOT_INPUT": 1, "RC_OVERRIDE_TIME": 0.2})
    assert (await outputs_after(peer, z=1000))[4] == 1300
    assert (await tick(peer, 4)).servo5_raw == 1300  # override expired, value held (no RC)
    assert (await tick(peer, 4)).servo5_raw == 1500  # failsafe: the sticks centred
    assert sim.ardusub.armed and sim.ardusub.pilot_failsafe
    assert (await outputs_after(peer, z=1000))[4] == 1300  # input back: failsafe over
    assert not sim.ardusub.pilot_failsafe


BUTTON = {function: 1 << i for i, function in enumerate(
    [ButtonFunction.NONE, ButtonFunction.MODE_MANUAL, ButtonFunction.MODE_DEPTH_HOLD,
     ButtonFunction.MODE_STABILIZE, ButtonFunction.DISARM, ButtonFunction.SHIFT,
     ButtonFunction.ARM])}


async def test_default_buttons_arm_disarm_and_change_modes(start_sim: Any) -> None:
    sim, peer = await start_sim(lockstep=True, start_armed=False, heartbeat_interval_s=0.1)
    manual(peer, buttons=BUTTON[ButtonFunction.ARM])  # button 6
    await peer.wait_for("SERVO_OUTPUT_RAW")
    assert sim.ardusub.armed
    manual(peer, buttons=BUTTON[ButtonFunction.MODE_DEPTH_HOLD])  # button 2
    await peer.wait_for("SERVO_OUTPUT_RAW")
    hb = await peer.wait_for("HEARTBEAT", lambda m: m.custom_mode == ArduSubMode.ALT_HOLD)
    assert hb.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    for _ in range(3):  # held: counted once
        manual(peer, buttons=BUTTON[ButtonFunction.DISARM])  # button 4
        await peer.wait_for("SERVO_OUTPUT_RAW")
    assert not sim.ardusub.armed
    presses = sim.ardusub.joystick.presses
    assert presses[ButtonFunction.ARM] == 1 and presses[ButtonFunction.DISARM] == 1
    assert presses[ButtonFunction.MODE_DEPTH_HOLD] == 1
    assert sim.button_presses() == {"arm": 1, "disarm": 1, "mode_depth_hold": 1}
    assert "buttons arm:1,disarm:1,mode_depth_hold:1" in sim.status_line()


async def test_gain_buttons_step_the_pilot_gain(start_sim: Any) -> None:
    sim, peer = await start_sim(lockstep=True)
    gain_inc = 1 << 11  # button 11: gain_inc (shifted: trim_pitch_dec)
    manual(peer, buttons=gain_inc)
    await peer.wait_for("SERVO_OUTPUT_RAW")
    manual(peer, x=600)  # released, sticks forward at the new gain
    out = servo_values(await peer.wait_for("SERVO_OUTPUT_RAW"))
    # gain 0.5 → 0.75 (JS_GAIN_MIN 0.25 .. MAX 1.0 in 4 steps): forward 600 → 0.45 → ±180 µs
    assert sim.ardusub.joystick.gain == pytest.approx(0.75)
    assert out[:4] == [1320, 1320, 1680, 1680]
    assert "#Gain is 75%" in peer.texts()
    shifted = gain_inc | 1 << 5  # with the shift button: trim_pitch_dec, not gain
    manual(peer, buttons=shifted)
    await peer.wait_for("SERVO_OUTPUT_RAW")
    assert sim.ardusub.joystick.gain == pytest.approx(0.75)
    assert sim.ardusub.joystick.presses[ButtonFunction.TRIM_PITCH_DEC] == 1
