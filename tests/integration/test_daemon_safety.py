"""Arming, input filtering, garbage, forwarding and shutdown of the real daemon process.

The failsafe's timing runs on simulated time in tests/service/test_daemon_failsafe.py."""

from __future__ import annotations

import signal
import time
from typing import Any

from tests.support.procs import manual_control

ARMED: dict[str, Any] = {"arming": {"start_armed": True}}


def _thrusting(m: Any) -> bool:
    return bool(m.chan1_raw != 1500)


def _neutral(m: Any) -> bool:
    return all(getattr(m, f"chan{i}_raw") == 1500 for i in range(1, 7))


def test_arm_disarm_commands(start: Any, gcs_for: Any, autopilot: Any) -> None:
    daemon = start()  # starts disarmed
    gcs = gcs_for(daemon)
    daemon.wait_status(lambda s: s["preflight"]["state"] == "passed")
    hb = gcs.recv("HEARTBEAT", 3.0, lambda m: m.get_srcComponent() == 191)
    assert hb is not None and not hb.base_mode & 128
    assert (hb.type, hb.autopilot) == (18, 8)  # ONBOARD_CONTROLLER, AUTOPILOT_INVALID
    manual_control(gcs, x=600)
    time.sleep(0.2)
    assert all(_neutral(m) for m in autopilot.collect(0.2, "RC_CHANNELS_OVERRIDE"))

    gcs.send(gcs.mav.command_long_encode(1, 191, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    ack = gcs.recv("COMMAND_ACK", 3.0, lambda m: m.command == 400)
    assert ack is not None and ack.result == 0
    assert (ack.target_system, ack.target_component) == (255, 190)
    hb = gcs.recv("HEARTBEAT", 3.0, lambda m: m.get_srcComponent() == 191 and m.base_mode & 128)
    assert hb is not None
    manual_control(gcs, x=600)
    assert autopilot.recv("RC_CHANNELS_OVERRIDE", 2.0, _thrusting) is not None

    gcs.send(gcs.mav.command_long_encode(1, 191, 400, 0, 0, 0, 0, 0, 0, 0, 0))
    ack = gcs.recv("COMMAND_ACK", 3.0, lambda m: m.command == 400)
    assert ack is not None and ack.result == 0
    manual_control(gcs, x=600)
    autopilot.drain()
    time.sleep(0.1)
    got = autopilot.collect(0.3, "RC_CHANNELS_OVERRIDE")
    assert got and all(_neutral(m) for m in got)
    status = daemon.wait_status(lambda s: s["daemon"]["arm_commands"] == 2)
    assert status["armed"] is False
    # script mode: one action arms both; the autopilot got the same two commands
    assert autopilot.arm_commands == [1.0, 0.0]

    # param1 other than 0 or 1 (NaN, 0.7) is refused and changes nothing
    for bad in (float("nan"), 0.7):
        gcs.send(gcs.mav.command_long_encode(1, 191, 400, 0, bad, 0, 0, 0, 0, 0, 0))
        ack = gcs.recv("COMMAND_ACK", 3.0, lambda m: m.command == 400)
        assert ack is not None and ack.result == 2  # MAV_RESULT_DENIED
    status = daemon.wait_status(lambda s: s["daemon"]["arm_refused"] == 2)
    assert status["armed"] is False


def test_follow_autopilot_armed_bit(start: Any, gcs_for: Any, autopilot: Any) -> None:
    daemon = start({"arming": {"follow_autopilot": True}})
    gcs = gcs_for(daemon)
    daemon.wait_status(lambda s: s["preflight"]["state"] == "passed")
    autopilot.armed = True  # the pilot armed ArduSub (a joystick button): its HEARTBEAT says so
    daemon.wait_status(lambda s: s["armed"] is True)
    manual_control(gcs, x=600)
    assert autopilot.recv("RC_CHANNELS_OVERRIDE", 2.0, _thrusting) is not None
    autopilot.armed = False
    daemon.wait_status(lambda s: s["armed"] is False)


def test_wrong_sender_target_and_garbage_ignored(start: Any, gcs_for: Any,
                                                 autopilot: Any) -> None:
    daemon = start(ARMED)
    intruder = gcs_for(daemon, system=200)
    gcs = gcs_for(daemon)
    for _ in range(3):
        manual_control(intruder, x=900)
        manual_control(gcs, x=900, target=2)
        gcs.send_bytes(b"\xfd\x09garbage-not-mavlink" + bytes(range(40)))
        gcs.send_bytes(b"\x00" * 7)
    time.sleep(0.3)
    got = autopilot.collect(0.3, "RC_CHANNELS_OVERRIDE")
    assert got and all(_neutral(m) for m in got)
    status = daemon.wait_status(
        lambda s: s["daemon"]["manual_wrong_sender"] == 3
        and s["daemon"]["manual_wrong_target"] == 3
        and s["links"]["gcs"]["bad_frames"] >= 3
    )
    assert status["daemon"]["manual_control"] == 0
    assert status["links"]["gcs"]["rejected_sender"] == 3
    # still serving the real pilot afterwards
    manual_control(gcs, x=900)
    assert autopilot.recv("RC_CHANNELS_OVERRIDE", 2.0, _thrusting) is not None
    assert daemon.proc.poll() is None


def test_out_of_range_sticks_clamped_and_counted(start: Any, gcs_for: Any,
                                                 autopilot: Any) -> None:
    daemon = start(ARMED)
    gcs = gcs_for(daemon)
    manual_control(gcs, x=1000)
    full = autopilot.recv("RC_CHANNELS_OVERRIDE", 2.0, _thrusting)
    manual_control(gcs, x=5000)
    over = autopilot.recv("RC_CHANNELS_OVERRIDE", 2.0, _thrusting)
    assert full is not None and over is not None
    assert over.chan1_raw == full.chan1_raw  # 5000 is treated as full stick
    daemon.wait_status(lambda s: s["pilot"]["clamped"] >= 1)


def test_gcs_receives_autopilot_heartbeat(start: Any, gcs_for: Any, autopilot: Any) -> None:
    daemon = start()
    gcs = gcs_for(daemon)
    assert autopilot.recv("RC_CHANNELS_OVERRIDE", 3.0) is not None
    daemon.wait_status(lambda s: s["links"]["gcs"]["peers"] == 1)
    autopilot.send(autopilot.mav.heartbeat_encode(12, 3, 0, 0, 3))
    hb = gcs.recv("HEARTBEAT", 3.0, lambda m: (m.get_srcSystem(), m.get_srcComponent()) == (1, 1))
    assert hb is not None and hb.type == 12
    # and the autopilot hears the GCS heartbeat the other way
    gcs.send(gcs.mav.heartbeat_encode(6, 8, 0, 0, 4))
    hb = autopilot.recv("HEARTBEAT", 3.0, lambda m: m.get_srcSystem() == 255)
    assert hb is not None


def test_sigterm_sends_neutral_and_exits_zero(start: Any, gcs_for: Any, autopilot: Any) -> None:
    daemon = start(ARMED)
    gcs = gcs_for(daemon)
    manual_control(gcs, x=800)
    assert autopilot.recv("RC_CHANNELS_OVERRIDE", 2.0, _thrusting) is not None
    manual_control(gcs, x=800)
    daemon.proc.send_signal(signal.SIGTERM)
    got = autopilot.collect(1.5, "RC_CHANNELS_OVERRIDE")
    assert daemon.proc.wait(10) == 0
    assert got and _neutral(got[-1])
    bye = [m for m in gcs.collect(0.3, "STATUSTEXT") if "stopping" in m.text]
    assert bye or "stop requested" in daemon.log_text()
    final = daemon.status()
    assert final["stopping"] is True and final["command"]["pwm_us"] == [1500] * 6
