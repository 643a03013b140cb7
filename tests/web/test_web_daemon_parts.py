"""The daemon's parts behind the page, without processes: the live frame's layout, the
thruster-test request and its command, the dive recorder's bounds."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from allocator import Allocator, load_vehicle
from mavlink_bridge import mavlink2
from service.daemon import dive_log
from service.daemon.arming import Arming
from service.daemon.dive_log import DiveRecorder, dive_files
from service.daemon.live_view import MAX_THRUSTERS, LiveSample, live_message
from service.daemon.motor_test import (
    MAX_DURATION_S,
    MotorTest,
    MotorTestRequest,
    answer_motor_test,
    single_thruster_allocation,
)
from tests.support.procs import VEHICLE_FILE


@pytest.fixture(scope="module")
def allocator() -> Allocator:
    return Allocator(load_vehicle(VEHICLE_FILE))


def _command(x: float, y: float, z: float, r: float, s: float = 0, t: float = 0,
             motor: int = 0) -> mavlink2.MAVLink_command_long_message:
    return mavlink2.MAVLink_command_long_message(1, 191, mavlink2.MAV_CMD_DO_MOTOR_TEST, 0,
                                                 x, y, z, r, s, t, motor)


def test_the_live_frame_round_trips(allocator: Allocator) -> None:
    command = allocator.allocate(np.array([200.0, 0, 0, 0, 0, 30.0]))  # saturates
    msg = live_message(command, (0.5, 0.0, -0.25, 1.0, 0.0, 0.0), flags=1 | 8, custom_mode=2,
                       depth=(3.5, 4.0), heading=(1.0, None), supply=(15.5, None),
                       preflight="passed")
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=191)
    decoded = mavlink2.MAVLink(None).parse_char(msg.pack(mav))
    sample = LiveSample.decode(decoded.data)
    assert sample is not None
    assert sample.sticks[:4] == (0.5, 0.0, -0.25, 1.0)
    assert sample.armed and sample.motor_test and not sample.failsafe
    assert sample.custom_mode == 2 and sample.preflight == "passed"
    assert sample.depth_m == 3.5 and sample.depth_target_m == 4.0
    assert sample.heading_target_rad is None and sample.measured_v is None
    assert sample.pwm_us == tuple(command.pwm_list())
    assert np.allclose(sample.thrust_n, command.thrust_n, atol=1e-4)
    assert np.allclose(sample.tau_achieved, command.tau_achieved, atol=1e-3)
    assert sample.saturated_upper == tuple(command.saturated_upper.tolist())
    assert any(sample.saturated_upper) or any(sample.saturated_lower)
    assert math.isclose(sample.scale, command.scale, rel_tol=1e-6)
    assert MAX_THRUSTERS >= 8
    assert LiveSample.decode([0.0] * 58) is None  # no thrusters: not a frame of ours


def test_a_thruster_test_request_is_judged_before_it_moves_anything() -> None:
    assert MotorTestRequest.parse(_command(7, 0, 50, 1), 6) == \
        "Thruster test: no thruster 7 (1..6)"
    assert "percent" in str(MotorTestRequest.parse(_command(1, 1, 1500, 1), 6))
    assert "out of [-100, 100]" in str(MotorTestRequest.parse(_command(1, 0, 150, 1), 6))
    assert "duration" in str(MotorTestRequest.parse(_command(1, 0, 50, 0), 6))
    assert "not a number" in str(MotorTestRequest.parse(_command(1, 0, math.nan, 1), 6))
    request = MotorTestRequest.parse(_command(3, 0, -50, 30), 6)
    assert isinstance(request, MotorTestRequest)
    assert request.index == 2 and request.fraction == -0.5 and request.duration_s == MAX_DURATION_S


def test_the_test_command_drives_one_thruster_inside_its_bounds(allocator: Allocator) -> None:
    test = MotorTest()
    request = MotorTestRequest.parse(_command(3, 0, -100, 1.0), 6)
    assert isinstance(request, MotorTestRequest)
    thrust_n = test.start(request, allocator, now_s=10.0)
    assert thrust_n == pytest.approx(allocator.f_min_n[2])
    command = test.current(10.5, armed=False)
    assert command is not None
    assert [i for i, f in enumerate(command.thrust_n) if f != 0] == [2]
    pwm = command.pwm_list()
    assert pwm[2] != 1500 and [p for i, p in enumerate(pwm) if i != 2] == [1500] * 5
    assert pwm[2] < 1500  # reverse thrust on a thruster that is not reversed
    assert single_thruster_allocation(allocator, [0, 0, -1e6, 0, 0, 0]).thrust_n[2] == \
        pytest.approx(allocator.f_min_n[2])  # never past its bound
    assert test.current(10.5, armed=True) is None  # arming ends it, for good
    assert test.current(10.6, armed=False) is None
    test.start(request, allocator, now_s=20.0)
    assert test.current(21.0, armed=False) is None  # over after its duration


def test_the_dive_log_keeps_its_bounds(tmp_path: Path, allocator: Allocator,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(dive_log, "MAX_DIVES", 3)
    recorder = DiveRecorder(tmp_path, 6, 2)
    command = allocator.allocate(np.array([40.0, 0, 0, 0, 0, 0]))
    for k in range(5):
        (tmp_path / f"dive-2026010{k}-000000.csv").write_text("old\n")
    recorder.begin(0.0)
    for i in range(20):
        recorder.sample(i * 0.1, 19, (0.4, 0, 0, 0), command, 2.0, 0.5, 16.0)
    path, rows, _ = recorder.take()
    assert path is not None and len(rows) == 21
    recorder.write(path, rows)
    recorder.end()
    recorder.prune()
    left = dive_files(tmp_path)
    assert len(left) == 3 and path in left  # the oldest went first
    header, first = path.read_text().splitlines()[:2]
    assert header.startswith("t_s,mode,stick_forward") and first.startswith("0,19,0.4")


def test_the_daemon_refuses_a_test_while_anything_is_armed(allocator: Allocator) -> None:
    drives: list[int] = []
    arming = Arming(False)
    control = SimpleNamespace(motor_test=MotorTest(), vehicle=allocator.vehicle, arming=arming,
                              stopped=False, allocator=allocator,
                              drive=lambda: drives.append(1))
    request = _command(2, 0, 20, 1.0)
    assert answer_motor_test(control, request, preflight_passed=False, now_s=0.0) == (
        mavlink2.MAV_RESULT_DENIED, "Thruster test refused: autopilot preflight not passed")
    arming.observe(True)  # the autopilot says armed; the daemon does not follow it here
    result, text = answer_motor_test(control, request, preflight_passed=True, now_s=0.0)
    assert result == mavlink2.MAV_RESULT_DENIED and "autopilot is armed" in text
    arming.observe(False)
    arming.command(True)
    assert answer_motor_test(control, request, preflight_passed=True, now_s=0.0)[1] == \
        "Thruster test refused: armed"
    assert drives == [] and control.motor_test.refused == 3
    arming.command(False)
    result, text = answer_motor_test(control, request, preflight_passed=True, now_s=0.0)
    assert result == mavlink2.MAV_RESULT_ACCEPTED and text.startswith("Thruster test: 2 at +")
    assert drives == [1] and control.motor_test.active(0.5)
