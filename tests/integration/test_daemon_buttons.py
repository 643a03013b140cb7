"""The pilot gain and the daemon's joystick buttons, over the wire: a pymavlink ground station
sends MANUAL_CONTROL with button edges to the real daemon; the ArduSub stand-in sees the
thrust it commands and the buttons passed on.

Gain buttons step 50 % → 75 % → 100 % (held at the maximum), each press answered with a
STATUSTEXT and the thrust scaled with it; a held button acts once; the mode buttons change the
assist mode (our HEARTBEAT's custom_mode); arm and disarm buttons arm and disarm both; the
daemon's buttons never reach the autopilot while every other button does; buttons of frames
the daemon refuses do nothing. The JS_GAIN_* parameters apply live from the ground station;
behind a router (one socket for both links) ArduSub's own functions on the daemon's buttons are
named by the preflight.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest

from allocator import Vehicle
from demo.stack import free_udp_port
from tests.support.fake_autopilot import FakeArduSub, SensorFeed
from tests.support.harness import Pilot
from tests.support.procs import (
    MavPeer,
    expected_allocation,
    running_daemon,
    statustexts,
    thruster_pwm,
)

X_STICK = 400  # 40 % surge: 40 N at full gain, inside the attainable set at every gain
HALF_GAIN: dict[str, Any] = {"pilot": {"gain": {"default": 0.5}},  # ArduSub's start value
                             "arming": {"start_armed": True}}
GAIN_UP, GAIN_DOWN = 1 << 11, 1 << 12  # ArduSub's own gain_inc / gain_dec buttons
PRESS_S = 0.25  # held for 5 frames at 20 Hz, longer than the debounce


def _press(pilot: Pilot, bits: int, hold_s: float = PRESS_S) -> None:
    pilot.buttons = bits
    time.sleep(hold_s)
    pilot.buttons = 0
    time.sleep(PRESS_S)


def _surge_pwm(vehicle: Vehicle, gain: float) -> list[int]:
    want = expected_allocation(vehicle, [X_STICK / 1000 * 100.0 * gain, 0, 0, 0, 0, 0])
    return [int(p) for p in want.pwm_us]


def _thrust_seen(autopilot: FakeArduSub, want: list[int]) -> bool:
    autopilot.drain()
    msg = autopilot.recv("RC_CHANNELS_OVERRIDE", 2.0, lambda m: thruster_pwm(m) == want)
    return msg is not None


def _gain_texts(gcs: MavPeer, seconds: float) -> list[str]:
    return [t for t in statustexts(gcs.collect(seconds)) if t.startswith("#Gain")]


def test_gain_buttons_step_the_gain_and_scale_the_thrust(start: Any, gcs_for: Any,
                                                         autopilot: FakeArduSub,
                                                         vehicle: Vehicle) -> None:
    daemon = start(HALF_GAIN)
    gcs = gcs_for(daemon)
    with Pilot(gcs, x=X_STICK) as pilot:
        assert _thrust_seen(autopilot, _surge_pwm(vehicle, 0.5)), daemon.log_text()
        assert _surge_pwm(vehicle, 0.5) != _surge_pwm(vehicle, 0.75)  # the steps show in PWM
        status = daemon.status()
        assert status["pilot"]["gain"] == 0.5 and status["pilot"]["presses"] == 0
        gcs.drain()
        _press(pilot, GAIN_UP)
        assert _gain_texts(gcs, 0.3) == ["#Gain: 75%"]
        assert _thrust_seen(autopilot, _surge_pwm(vehicle, 0.75))
        _press(pilot, GAIN_UP)
        _press(pilot, GAIN_UP)  # already at JS_GAIN_MAX: answered, held there
        assert _gain_texts(gcs, 0.3) == ["#Gain: 100%", "#Gain: 100%"]
        assert _thrust_seen(autopilot, _surge_pwm(vehicle, 1.0))
        # held for a second (20 frames): one step down, not twenty
        _press(pilot, GAIN_DOWN, hold_s=1.0)
        assert _gain_texts(gcs, 0.3) == ["#Gain: 75%"]
        assert _thrust_seen(autopilot, _surge_pwm(vehicle, 0.75))
        status = daemon.wait_status(lambda s: s["pilot"]["presses"] == 4)
        assert status["pilot"]["gain"] == 0.75
    named = gcs.recv("NAMED_VALUE_FLOAT", 2.0, lambda m: m.name == "PILOT_GAIN")
    assert named is not None and named.value == pytest.approx(0.75)


def test_daemon_buttons_are_cleared_for_the_autopilot_others_pass(
        start: Any, gcs_for: Any, autopilot: FakeArduSub) -> None:
    daemon = start(HALF_GAIN)
    gcs = gcs_for(daemon)
    daemon.wait_status(lambda s: s["preflight"]["state"] == "passed")
    # 6 (ArduSub's arm), 13 (lights) and 16 (buttons2 bit 0) are ArduSub's; 3, 11 are ours
    with Pilot(gcs) as pilot:
        time.sleep(0.2)
        autopilot.drain()
        pilot.buttons = 1 << 16 | 1 << 13 | 1 << 11 | 1 << 6 | 1 << 3
        forwarded = autopilot.recv("MANUAL_CONTROL", 2.0,
                                   lambda m: m.get_srcSystem() == 255 and m.buttons != 0)
        assert forwarded is not None, daemon.log_text()
        assert forwarded.buttons == 1 << 13 | 1 << 6 and forwarded.buttons2 == 0b1
        time.sleep(0.3)
    status = daemon.wait_status(lambda s: s["pilot"]["presses"] == 2)  # 11 and 3 acted here
    assert status["pilot"]["gain"] == 0.75
    assert status["autopilot"]["manual"]["buttons_masked"] >= 1
    assert status["pilot"]["buttons"] == {"1": "mode_manual", "2": "mode_depth_hold",
                                          "3": "mode_stabilize", "11": "gain_up",
                                          "12": "gain_down"}


def test_mode_buttons_change_the_assist_mode(start: Any, gcs_for: Any,
                                             autopilot: FakeArduSub) -> None:
    daemon = start(HALF_GAIN)
    gcs = gcs_for(daemon)
    sensors = SensorFeed(autopilot)
    sensors.start()
    try:
        with Pilot(gcs) as pilot:
            daemon.wait_status(lambda s: s["assist"]["depth_m"] is not None)
            for button, custom_mode, label in ((3, 0, "STABILIZE"), (2, 2, "DEPTH HOLD"),
                                               (1, 19, "MANUAL")):
                _press(pilot, 1 << button)
                hb = gcs.recv("HEARTBEAT", 3.0, lambda m, c=custom_mode:
                              m.get_srcComponent() == 191 and m.custom_mode == c)
                assert hb is not None, (label, daemon.log_text())
                daemon.wait_status(lambda s, want=label: s["assist"]["mode"] == want)
    finally:
        sensors.stop.set()
        sensors.join()


def test_arm_and_disarm_buttons_when_configured(start: Any, gcs_for: Any,
                                                autopilot: FakeArduSub) -> None:
    daemon = start({"pilot": {"buttons": {4: "disarm", 6: "arm"}}})
    gcs = gcs_for(daemon)
    daemon.wait_status(lambda s: s["preflight"]["state"] == "passed")
    with Pilot(gcs) as pilot:
        time.sleep(0.2)
        assert daemon.status()["armed"] is False
        gcs.drain()
        _press(pilot, 1 << 6)
        status = daemon.wait_status(lambda s: s["armed"] and s["autopilot"]["armed"])
        assert autopilot.arm_commands == [1.0]  # script mode: the autopilot armed with us
        assert "Thrust allocator armed" in statustexts(gcs.collect(0.3))
        _press(pilot, 1 << 4)
        daemon.wait_status(lambda s: not s["armed"] and s["autopilot"]["armed"] is False)
        assert autopilot.arm_commands == [1.0, 0.0]
        assert status["pilot"]["buttons"] == {"4": "disarm", "6": "arm"}


def test_held_while_connecting_and_refused_frames_do_nothing(start: Any, gcs_for: Any,
                                                            autopilot: FakeArduSub) -> None:
    daemon = start(HALF_GAIN)
    gcs = gcs_for(daemon)
    stranger = gcs_for(daemon, system=254)  # not in pilot.gcs_system_ids
    daemon.wait_status(lambda s: s["preflight"]["state"] == "passed")
    for seq in range(10):  # another system's frames: refused, their buttons too
        stranger.send(stranger.mav.manual_control_encode(1, 0, 0, 500, 0, GAIN_UP * (seq % 2)))
        gcs.send(gcs.mav.manual_control_encode(7, 0, 0, 500, 0, GAIN_UP * (seq % 2)))  # not us
        time.sleep(0.05)
    with Pilot(gcs, buttons=GAIN_UP) as pilot:  # held from the first frame: not a press
        time.sleep(0.5)
        pilot.buttons = 0
        time.sleep(0.3)
        status = daemon.wait_status(lambda s: s["daemon"]["manual_control"] >= 10)
        assert status["daemon"]["manual_wrong_sender"] >= 10
        assert status["daemon"]["manual_wrong_target"] >= 10
        assert status["pilot"]["gain"] == 0.5 and status["pilot"]["held_at_start"] == 1
        _press(pilot, GAIN_UP)  # a real press, for contrast
        assert daemon.wait_status(lambda s: s["pilot"]["presses"] == 1)["pilot"]["gain"] == 0.75


def _param_set(gcs: MavPeer, name: str, value: float) -> tuple[float | None, list[str]]:
    """The PARAM_VALUE answered and the gain STATUSTEXTs that came with it."""
    gcs.drain()
    gcs.send(gcs.mav.param_set_encode(1, 191, name.encode(), value, 9))  # REAL32
    msgs = gcs.collect(0.6)
    values = [m.param_value for m in msgs if m.get_type() == "PARAM_VALUE" and m.param_id == name]
    texts = [t for t in statustexts(msgs) if t.startswith("#Gain")]
    return (values[0] if values else None), texts


def test_gain_parameters_from_the_ground_station(start: Any, gcs_for: Any,
                                                 autopilot: FakeArduSub, vehicle: Vehicle) -> None:
    daemon = start(HALF_GAIN)
    gcs = gcs_for(daemon)
    with Pilot(gcs, x=X_STICK):
        assert _thrust_seen(autopilot, _surge_pwm(vehicle, 0.5)), daemon.log_text()
        # a new default is the gain asked for now
        assert _param_set(gcs, "JS_GAIN_DEFAULT", 0.8) == (pytest.approx(0.8), ["#Gain: 80%"])
        assert _thrust_seen(autopilot, _surge_pwm(vehicle, 0.8))
        # a lower maximum brings the gain in force down to it
        assert _param_set(gcs, "JS_GAIN_MAX", 0.6) == (pytest.approx(0.6), ["#Gain: 60%"])
        assert _thrust_seen(autopilot, _surge_pwm(vehicle, 0.6))
        # a minimum above the maximum is refused: the old value answered, the gain unchanged
        assert _param_set(gcs, "JS_GAIN_MIN", 0.7) == (pytest.approx(0.25), [])
        # REAL32 parameters: 0.6 is held as the float32 nearest to it
        status = daemon.wait_status(lambda s: abs(s["pilot"]["gain"] - 0.6) < 1e-6)
        assert status["pilot"]["gain_limits"] == pytest.approx(
            {"default": 0.8, "min": 0.25, "max": 0.6, "steps": 4})


def test_behind_a_router_ardusubs_own_functions_on_the_daemons_buttons_are_named(
        tmp_path: Path) -> None:
    url = f"udpin:127.0.0.1:{free_udp_port()}"
    with running_daemon(tmp_path, autopilot_port=1, config=HALF_GAIN,
                        extra_args=["--gcs", url, "--autopilot", url]) as daemon, \
            FakeArduSub(remote=daemon.gcs_address) as autopilot:
        # ArduSub's defaults on the daemon's buttons 11 and 12 (gain_inc, gain_dec), 1-3 off
        autopilot.params.update({"BTN1_FUNCTION": 0, "BTN2_FUNCTION": 0, "BTN3_FUNCTION": 0,
                                 "BTN11_FUNCTION": 42, "BTN12_FUNCTION": 43})
        autopilot.send(autopilot.mav.heartbeat_encode(12, 3, 0, 0, 4))
        status = daemon.wait_status(lambda s: s["armed"])  # the findings do not stop arming
        found = {f["parameter"]: f for f in status["preflight"]["findings"]}
        assert set(found) == {"BTN11_FUNCTION", "BTN12_FUNCTION"}
        assert not found["BTN11_FUNCTION"]["fatal"] and "gain_up" in found["BTN11_FUNCTION"]["text"]
