"""The daemon's pilot-assist modes on simulated time, against the ArduSub stand-in: streams asked
for after the preflight, DEPTH HOLD refused without a depth source, accepted with one, dropped
to MANUAL (with a STATUSTEXT) when the depth goes stale; commanded depths; the oscillation guard.

The daemon in this process on a virtual-time loop (`tests.support.sim_daemon`), the sensors a
task of the same loop at 25 Hz of simulated time: the assists' loop, the depth's staleness and
the guard's windows run on the daemon's clock, so a closed loop that took seconds of wall time
(and a thread's luck on a loaded machine) as a real process in tests/integration is exact here
and takes a fraction of a second."""

from __future__ import annotations

import time
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.support.procs import MavPeer
from tests.support.sim_daemon import SimDaemon

ARMED: dict[str, Any] = {"arming": {"start_armed": True}, "output": {"rate_hz": 50.0}}
SET_MODE = int(mavlink2.MAV_CMD_DO_SET_MODE)
SET_INTERVAL = int(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL)


def _set_mode(gcs: MavPeer, mode: int) -> int:
    gcs.send(gcs.mav.command_long_encode(1, 191, SET_MODE, 0, 1.0, float(mode), 0, 0, 0, 0, 0))
    ack = gcs.recv("COMMAND_ACK", 2.0, lambda m: m.command == SET_MODE)
    assert ack is not None
    return int(ack.result)


def test_depth_hold_needs_a_depth_source_and_drops_when_it_goes_stale(sim: SimDaemon) -> None:
    daemon = sim.start(ARMED)
    autopilot = sim.autopilot
    gcs = sim.gcs()
    asked = autopilot.recv("COMMAND_LONG", 5.0,
                           lambda m: m.command == SET_INTERVAL and m.param1 == 33)
    assert asked is not None and asked.param2 == 40_000  # GLOBAL_POSITION_INT (EKF) at 25 Hz

    assert _set_mode(gcs, 2) == int(mavlink2.MAV_RESULT_DENIED)
    refused = gcs.recv("STATUSTEXT", 2.0, lambda m: "refused" in m.text)
    assert refused is not None and "DEPTH HOLD" in refused.text

    with sim.sensors() as sensors:
        sim.run_for(0.5)
        assert _set_mode(gcs, 2) == int(mavlink2.MAV_RESULT_ACCEPTED)
        hb = gcs.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == 2)
        assert hb is not None
        status = daemon.wait_status(lambda s: s["assist"]["mode"] == "DEPTH HOLD")
        assert status["assist"]["depth_m"] == pytest.approx(2.0, abs=0.05)
        sensors.depth_on = False
        depth_off_s = sim.now()
        dropped = gcs.recv("STATUSTEXT", 3.0, lambda m: "MANUAL" in m.text)
        assert dropped is not None and "no depth" in dropped.text
        dropped_after_s = sim.now() - depth_off_s
        daemon.wait_status(lambda s: s["assist"]["mode"] == "MANUAL")
    print(f"depth stale: MANUAL {dropped_after_s:.3f} s after the last pressure")
    assert 0.0 < dropped_after_s <= 1.0  # the depth's staleness, not a 3 s wait


def _depth_target(gcs: MavPeer, alt_m: float, *, frame: int = 6, component: int = 191,
                  mask: int = 0b0000_1101_1111_1011, sticks: bool = True) -> None:
    if sticks:  # pilot input first: out of failsafe, the loops engaged
        gcs.send(gcs.mav.manual_control_encode(1, 0, 0, 500, 0, 0))
    gcs.send(gcs.mav.set_position_target_global_int_encode(
        0, 1, component, frame, mask, 0, 0, alt_m, 0, 0, 0, 0, 0, 0, 0, 0))


def _refusal(gcs: MavPeer, word: str) -> str:
    text = gcs.recv("STATUSTEXT", 2.0, lambda m: "target refused" in m.text
                    and word in m.text)
    assert text is not None, f"no refusal saying {word!r}"
    return str(text.text)


def test_a_commanded_depth_is_taken_in_depth_hold_only(sim: SimDaemon) -> None:
    daemon = sim.start(ARMED)
    autopilot = sim.autopilot
    gcs = sim.gcs()
    with sim.sensors():
        sim.run_for(0.5)
        _depth_target(gcs, -3.0, sticks=False)
        _refusal(gcs, "not in DEPTH HOLD")  # MANUAL
        assert _set_mode(gcs, 2) == int(mavlink2.MAV_RESULT_ACCEPTED)
        _depth_target(gcs, -3.0, sticks=False)  # no pilot input yet: in failsafe
        _refusal(gcs, "failsafe")
        _depth_target(gcs, -3.0, frame=5)  # MAV_FRAME_GLOBAL_INT: above mean sea level
        _refusal(gcs, "frame 5")
        _depth_target(gcs, float("nan"))
        _refusal(gcs, "not finite")
        _depth_target(gcs, -3.0, mask=0b0000_1101_1111_1111)  # z ignored too
        _refusal(gcs, "z ignored")
        _depth_target(gcs, 5.0)  # 5 m above the surface
        _refusal(gcs, "out of range")
        _depth_target(gcs, -3.0, component=0)  # the autopilot's business: forwarded
        assert autopilot.recv("SET_POSITION_TARGET_GLOBAL_INT", 2.0) is not None
        status = daemon.wait_status(lambda s: s["assist"]["position_targets"]["not_ours"] == 1)
        assert status["assist"]["depth_target_m"] == pytest.approx(2.0, abs=0.05)

        _depth_target(gcs, -3.0)
        said = gcs.recv("STATUSTEXT", 2.0, lambda m: "depth target 3.00 m" in m.text)
        assert said is not None
        # the depth loop takes it in its next cycle (the status shows the target in use)
        status = daemon.wait_status(
            lambda s: s["assist"]["position_targets"]["accepted"] == 1
            and s["assist"]["depth_target_m"] == pytest.approx(3.0), timeout_s=0.1)
        assert status["assist"]["position_targets"] == {
            "accepted": 1, "not_ours": 1, "z_ignored": 1, "bad_frame": 1, "bad_value": 2,
            "wrong_mode": 1, "no_depth": 0, "disengaged": 1}

        # A flood of garbage targets: counted, said at most once per 2 s, the mode kept.
        gcs.drain()
        for _ in range(200):
            _depth_target(gcs, float("inf"), sticks=False)
        texts = [m for m in gcs.collect(1.0, "STATUSTEXT") if "target refused" in m.text]
        status = daemon.wait_status(
            lambda s: s["assist"]["position_targets"]["bad_value"] == 202)
        assert len(texts) <= 1
        assert status["assist"]["mode"] == "DEPTH HOLD"


def _fly(gcs: MavPeer, seconds: float, word: str = "") -> Any:
    """Centred sticks for ``seconds`` of simulated time (the loops engaged); the first
    STATUSTEXT with ``word``."""
    deadline = gcs.now() + seconds
    while gcs.now() < deadline:
        gcs.send(gcs.mav.manual_control_encode(1, 0, 0, 500, 0, 0))
        said = gcs.recv("STATUSTEXT", 0.05, lambda m: bool(word) and word in m.text)
        if said is not None:
            return said
    return None


def test_an_oscillating_roll_drops_to_manual_once_and_the_pilot_may_ask_again(
        sim: SimDaemon) -> None:
    daemon = sim.start(ARMED)
    gcs = sim.gcs()
    with sim.sensors() as sensors:
        sim.run_for(0.5)
        assert _set_mode(gcs, 0) == int(mavlink2.MAV_RESULT_ACCEPTED)
        assert _fly(gcs, 1.0, "oscillating") is None  # level: nothing to see
        status = daemon.wait_status(lambda s: s["assist"]["mode"] == "STABILIZE")
        assert status["assist"]["guard"]["trips"] == {"depth": 0, "roll": 0, "pitch": 0,
                                                      "yaw": 0}
        arm = status["assist"]["arm"]  # level with the sticks centred: no force, no arm learned
        assert arm["learning"] is True and arm["height_error_m"] == 0.0
        sensors.roll_rocking_rad = 0.35  # ±20° at 3 Hz: the roll loop bangs to its bound
        rocking_s = sim.now()
        said = _fly(gcs, 5.0, "oscillating")
        assert said is not None and said.text == "ASSIST: ROLL oscillating, MANUAL"
        tripped_after_s = sim.now() - rocking_s
        assert said.severity == mavlink2.MAV_SEVERITY_WARNING
        assert gcs.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == 19) is not None
        assert _fly(gcs, 1.5, "oscillating") is None  # still rocking: it stays MANUAL, said once
        guard = daemon.wait_status(lambda s: s["assist"]["mode"] == "MANUAL")["assist"]["guard"]
        assert guard["trips"]["roll"] == 1 and guard["tripped"] == "roll"
        assert guard["last_axis"] == "roll"
        assert guard["last_criterion"] in ("saturated_reversals", "hold_swing")
        assert 0.0 <= guard["last_age_s"] < 10.0
        assert abs(guard["last_time_unix"] + guard["last_age_s"] - time.time()) < 5.0
        # The pilot asks again: accepted, the trip cleared; switched off, rocking is let be.
        gcs.send(gcs.mav.param_set_encode(1, 191, b"AS_GUARD", 0.0, 9))
        assert gcs.recv("PARAM_VALUE", 2.0, lambda m: m.param_id == "AS_GUARD") is not None
        assert _set_mode(gcs, 0) == int(mavlink2.MAV_RESULT_ACCEPTED)
        assert _fly(gcs, 2.5, "oscillating") is None
        guard = daemon.wait_status(lambda s: s["assist"]["mode"] == "STABILIZE"
                                   and s["assist"]["guard"]["tripped"] is None)["assist"]["guard"]
        assert guard["enabled"] is False and guard["trips"]["roll"] == 1
    print(f"rocking roll: MANUAL {tripped_after_s:.2f} s after it began")
    assert tripped_after_s < 5.0
