"""Preflight against the autopilot, with the real daemon and an ArduSub stand-in over UDP:
a set-up that cannot work is refused at arming with the reason; fixing it from the ground
station clears it; an autopilot reboot voids the check; the pilot's MANUAL_CONTROL reaches the
autopilot as from the pilot, buttons and sticks as configured."""

from __future__ import annotations

import time
from typing import Any

from tests.support.fake_autopilot import SCRIPT_SETUP, SERVO_SETUP
from tests.support.procs import manual_control, statustexts

ARM = (1, 191, 400, 0, 1, 0, 0, 0, 0, 0, 0)  # COMMAND_LONG to our component, param1 = 1


def _arm(gcs: Any) -> tuple[Any, str]:
    """Send an arm to our component; the COMMAND_ACK and the STATUSTEXTs that came with it."""
    gcs.drain()
    gcs.send(gcs.mav.command_long_encode(*ARM))
    msgs = gcs.collect(1.0)
    acks = [m for m in msgs if m.get_type() == "COMMAND_ACK" and m.command == 400]
    return (acks[0] if acks else None), " ".join(statustexts(msgs))


def _texts(gcs: Any, seconds: float) -> list[str]:
    return statustexts(gcs.collect(seconds))


def test_script_not_installed_refused_then_fixed_from_the_gcs(start: Any, gcs_for: Any,
                                                              autopilot: Any) -> None:
    for name in [n for n in autopilot.params if n.startswith("RVA_")]:
        del autopilot.params[name]  # SCR_ENABLE=1 but no script: no RVA_ parameters
    daemon = start()
    gcs = gcs_for(daemon)
    status = daemon.wait_status(lambda s: s["preflight"]["state"] == "refused")
    [finding] = status["preflight"]["findings"]
    assert finding["parameter"] == "RVA_VER" and finding["found"] is None and finding["fatal"]
    ack, text = _arm(gcs)
    assert ack is not None and ack.result == 2  # MAV_RESULT_DENIED
    assert "Arming refused" in text and "rovalloc.lua is not running" in text
    assert daemon.status()["armed"] is False
    assert autopilot.arm_commands == []  # a refused arm is not passed to the autopilot

    # the script starts (its parameters appear, announced by PARAM_VALUE): checked again at once
    for name in ("RVA_SYSID", "RVA_COMPID", "RVA_HOLD_MS", "RVA_FALLBACK", "RVA_OUT_MASK",
                 "RVA_PWM_MIN", "RVA_PWM_MAX", "RVA_VER"):
        autopilot.set_param(name, SCRIPT_SETUP[name])
    status = daemon.wait_status(lambda s: s["preflight"]["state"] == "passed")
    assert status["preflight"]["findings"] == []
    ack, _ = _arm(gcs)
    assert ack is not None and ack.result == 0
    daemon.wait_status(lambda s: s["armed"] and s["autopilot"]["armed"])
    assert autopilot.arm_commands == [1.0]


def test_gcs_sysid_equal_to_ours_refused_and_disarms_when_it_changes(start: Any, gcs_for: Any,
                                                                     autopilot: Any) -> None:
    daemon = start({"arming": {"start_armed": True}})
    gcs = gcs_for(daemon)
    autopilot.set_param("MAV_GCS_SYSID", 1)  # ArduSub would take our frames as its RC input
    status = daemon.wait_status(lambda s: s["preflight"]["state"] == "refused" and not s["armed"])
    [finding] = status["preflight"]["findings"]
    assert finding["parameter"] == "MAV_GCS_SYSID" and finding["found"] == 1
    ack, text = _arm(gcs)
    assert ack is not None and ack.result == 2
    assert "Arming refused: MAV_GCS_SYSID is 1" in text


def test_autopilot_arm_not_followed_while_refused(start: Any, gcs_for: Any,
                                                  autopilot: Any) -> None:
    autopilot.params["RVA_HOLD_MS"] = 50  # shorter than 5 output periods at 50 Hz
    daemon = start()
    gcs = gcs_for(daemon)
    daemon.wait_status(lambda s: s["preflight"]["state"] == "refused")
    autopilot.armed = True  # the pilot arms ArduSub with a joystick button
    text = " ".join(_texts(gcs, 1.5))
    assert "Autopilot armed, thrust allocator refused" in text and "RVA_HOLD_MS" in text
    status = daemon.wait_status(lambda s: s["autopilot"]["armed"] is True)
    assert status["armed"] is False


def test_autopilot_reboot_disarms_and_checks_again(start: Any, gcs_for: Any,
                                                   autopilot: Any) -> None:
    daemon = start({"arming": {"start_armed": True}})
    gcs = gcs_for(daemon)
    reads = len(autopilot.reads)
    autopilot.alive = False  # rebooting: no heartbeat, no answers
    status = daemon.wait_status(lambda s: s["preflight"]["state"] == "waiting", timeout_s=6.0)
    assert status["armed"] is False and status["preflight"]["restarts"] == 1
    ack, _ = _arm(gcs)
    assert ack is not None and ack.result == 2
    autopilot.armed = False
    autopilot.alive = True
    status = daemon.wait_status(lambda s: s["preflight"]["runs"] == 2)
    assert status["preflight"]["state"] == "passed" and status["armed"] is False
    assert len(autopilot.reads) > reads  # the parameters were read again


def test_autopilot_refusing_our_arm_disarms_us(start: Any, gcs_for: Any, autopilot: Any) -> None:
    autopilot.arm_result = 4  # MAV_RESULT_FAILED: e.g. its own pre-arm checks
    daemon = start()
    gcs = gcs_for(daemon)
    daemon.wait_status(lambda s: s["preflight"]["state"] == "passed")
    ack, text = _arm(gcs)
    assert ack is not None and ack.result == 0
    assert "Autopilot refused to arm" in text
    assert daemon.wait_status(lambda s: not s["armed"])["autopilot"]["armed"] is False


def _forwarded(autopilot: Any) -> Any:
    return autopilot.recv("MANUAL_CONTROL", 3.0, lambda m: m.get_srcSystem() == 255)


def test_pilot_buttons_reach_the_autopilot_sticks_neutral(start: Any, gcs_for: Any,
                                                          autopilot: Any) -> None:
    daemon = start({"pilot": {"buttons": {3: "reserved", 17: "reserved"}}})
    gcs = gcs_for(daemon)
    daemon.wait_status(lambda s: s["preflight"]["state"] == "passed")
    gcs.send(gcs.mav.manual_control_encode(1, 700, -300, 900, 250, 0b1001 | 0b10, 0b11))
    msg = _forwarded(autopilot)
    assert msg is not None, daemon.log_text()
    assert (msg.get_srcSystem(), msg.get_srcComponent()) == (255, 190)  # as from the pilot
    assert msg.target == 1
    assert (msg.x, msg.y, msg.z, msg.r) == (0, 0, 500, 0)  # fallback neutral
    assert msg.buttons == 0b0011 and msg.buttons2 == 0b01  # buttons 3 and 17 are ours
    status = daemon.wait_status(lambda s: s["autopilot"]["manual"]["forwarded"] >= 1)
    assert status["autopilot"]["manual"]["buttons_masked"] == 1


def test_fallback_autopilot_forwards_live_sticks(start: Any, gcs_for: Any,
                                                 autopilot: Any) -> None:
    autopilot.params["RVA_FALLBACK"] = 1
    daemon = start({"autopilot": {"fallback": "autopilot"}})
    gcs = gcs_for(daemon)
    daemon.wait_status(lambda s: s["preflight"]["state"] == "passed")
    manual_control(gcs, x=700, z=900, r=-250)
    msg = _forwarded(autopilot)
    assert msg is not None and (msg.x, msg.z, msg.r) == (700, 900, -250)


def test_fallback_setting_must_agree_with_the_script(start: Any, autopilot: Any) -> None:
    daemon = start({"autopilot": {"fallback": "autopilot"}})  # the script says 0: neutral
    status = daemon.wait_status(lambda s: s["preflight"]["state"] == "refused")
    assert [f["parameter"] for f in status["preflight"]["findings"]] == ["RVA_FALLBACK"]


def _servo_commands(msgs: list[Any]) -> list[int]:
    return [int(m.param1) for m in msgs if m.get_type() == "COMMAND_LONG" and m.command == 183]


def test_servo_mode_never_commands_a_motor_output(start: Any, gcs_for: Any,
                                                  autopilot: Any) -> None:
    # stock ArduSub: SERVO1..6_FUNCTION = Motor1..6, which refuses DO_SET_SERVO
    daemon = start({"output": {"mode": "servo"}})
    gcs = gcs_for(daemon)
    status = daemon.wait_status(lambda s: s["preflight"]["state"] == "refused")
    assert len(status["preflight"]["findings"]) == 6
    for _ in range(10):
        manual_control(gcs, x=600)
        time.sleep(0.05)
    assert _servo_commands(autopilot.collect(1.0)) == []
    assert daemon.status()["autopilot"]["servo_allowed"] == []


def test_servo_output_closed_when_its_function_becomes_motor(start: Any, gcs_for: Any,
                                                            autopilot: Any) -> None:
    autopilot.params.update(SERVO_SETUP)
    daemon = start({"output": {"mode": "servo"}})
    daemon.wait_status(lambda s: s["autopilot"]["servo_allowed"] == [1, 2, 3, 4, 5, 6])
    assert set(_servo_commands(autopilot.collect(0.3))) == {1, 2, 3, 4, 5, 6}
    autopilot.set_param("SERVO3_FUNCTION", 35)  # Motor3
    daemon.wait_status(lambda s: s["autopilot"]["servo_allowed"] == [1, 2, 4, 5, 6])
    autopilot.drain()
    assert set(_servo_commands(autopilot.collect(0.3))) == {1, 2, 4, 5, 6}
