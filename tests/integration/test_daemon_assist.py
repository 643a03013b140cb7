"""The daemon's pilot-assist modes against the ArduSub stand-in: streams asked for after the
preflight, DEPTH HOLD refused without a depth source, accepted with one, dropped to MANUAL
(with a STATUSTEXT) when the depth goes stale."""

from __future__ import annotations

import time
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.support.fake_autopilot import FakeArduSub, SensorFeed
from tests.support.procs import MavPeer

ARMED: dict[str, Any] = {"arming": {"start_armed": True}, "output": {"rate_hz": 50.0}}
SET_MODE = int(mavlink2.MAV_CMD_DO_SET_MODE)
SET_INTERVAL = int(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL)


def _set_mode(gcs: MavPeer, mode: int) -> int:
    gcs.send(gcs.mav.command_long_encode(1, 191, SET_MODE, 0, 1.0, float(mode), 0, 0, 0, 0, 0))
    ack = gcs.recv("COMMAND_ACK", 2.0, lambda m: m.command == SET_MODE)
    assert ack is not None
    return int(ack.result)


def test_depth_hold_needs_a_depth_source_and_drops_when_it_goes_stale(
        start: Any, gcs_for: Any, autopilot: FakeArduSub) -> None:
    daemon = start(ARMED)
    gcs = gcs_for(daemon)
    asked = autopilot.recv("COMMAND_LONG", 5.0,
                           lambda m: m.command == SET_INTERVAL and m.param1 == 137)
    assert asked is not None and asked.param2 == 40_000  # SCALED_PRESSURE2 at 25 Hz

    assert _set_mode(gcs, 2) == int(mavlink2.MAV_RESULT_DENIED)
    refused = gcs.recv("STATUSTEXT", 2.0, lambda m: "refused" in m.text)
    assert refused is not None and "DEPTH HOLD" in refused.text

    sensors = SensorFeed(autopilot)
    sensors.start()
    try:
        time.sleep(0.5)
        assert _set_mode(gcs, 2) == int(mavlink2.MAV_RESULT_ACCEPTED)
        hb = gcs.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == 2)
        assert hb is not None
        status = daemon.wait_status(lambda s: s["assist"]["mode"] == "DEPTH HOLD")
        assert status["assist"]["depth_m"] == pytest.approx(2.0, abs=0.05)
        sensors.depth_on = False
        dropped = gcs.recv("STATUSTEXT", 3.0, lambda m: "MANUAL" in m.text)
        assert dropped is not None and "no depth" in dropped.text
        daemon.wait_status(lambda s: s["assist"]["mode"] == "MANUAL")
    finally:
        sensors.stop.set()
        sensors.join()

