"""The daemon follows the autopilot's battery voltage, and only the autopilot's: SYS_STATUS asked
for after the preflight, the allocator rebuilt at the measured voltage, a ground station's
SYS_STATUS and implausible values ignored, SUPPLY_V again (with a STATUSTEXT) when it goes stale.

The daemon in this process on a virtual-time loop (`tests.support.sim_daemon`), the autopilot's
SYS_STATUS a task of the same loop at 5 Hz of simulated time: the filter, the staleness
(`battery.stale_s` 1 s) and the rebuilds run on the daemon's clock, so the fallback is checked
to come within a stale time of the last sample, not within a 5 s wait of wall time (as it was
against the real process in tests/integration)."""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from tests.support.sim_daemon import SimDaemon

SET_INTERVAL = int(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL)
CONFIG: dict[str, Any] = {"arming": {"start_armed": True}, "output": {"rate_hz": 50.0},
                          "battery": {"stale_s": 1.0}}


def sys_status(mv: int) -> Any:
    return mavlink2.MAVLink_sys_status_message(0, 0, 0, 0, mv, -1, -1, 0, 0, 0, 0, 0, 0)


def test_follows_the_autopilot_only_and_falls_back_when_stale(sim: SimDaemon) -> None:
    daemon = sim.start(CONFIG)
    autopilot = sim.autopilot
    gcs = sim.gcs()
    asked = autopilot.recv("COMMAND_LONG", 5.0,
                           lambda m: m.command == SET_INTERVAL and m.param1 == 1)
    assert asked is not None and asked.param2 == 500_000  # SYS_STATUS at ArduSub's 2 Hz
    status = daemon.status()
    assert status["supply"]["source"] == "fallback" and status["supply"]["voltage_v"] == 16.0

    battery = {"mv": 14_000}  # SYS_STATUS from the autopilot at 5 Hz, this voltage (mV)
    with sim.every(0.2, lambda: autopilot.send(sys_status(battery["mv"]))):
        status = daemon.wait_status(lambda s: s["supply"]["source"] == "telemetry")
        assert status["supply"]["voltage_v"] == 14.0
        assert status["allocator"]["supply_voltage_v"] == 14.0 and status["daemon"]["rebuilds"] == 1
        # the same message from the ground station is routed on, never read
        for _ in range(20):
            gcs.send(sys_status(13_800))  # within a jump: it would move the filter
        battery["mv"] = 25_000  # outside the thrust table
        daemon.wait_status(lambda s: s["supply"]["implausible"] >= 3)
        battery["mv"] = 14_000
        status = daemon.wait_status(lambda s: s["supply"]["accepted"] >= 3 + status["supply"][
            "accepted"])
        assert status["supply"]["measured_v"] == 14.0 and status["supply"]["voltage_v"] == 14.0
        gcs.collect(0.5)  # what queued meanwhile: room for the STATUSTEXT to come
        last_sample_s = sim.now()
    lost = gcs.recv("STATUSTEXT", 5.0, lambda m: "Battery voltage lost" in m.text)
    assert lost is not None and lost.severity == mavlink2.MAV_SEVERITY_WARNING
    # stale battery.stale_s (1 s) after the last sample (up to one sample period before
    # last_sample_s), said within a second of that (here 1.3 s after last_sample_s)
    assert 1.0 - 0.2 <= sim.now() - last_sample_s <= 1.0 + 1.0
    status = daemon.wait_status(lambda s: s["supply"]["source"] == "fallback", timeout_s=0.1)
    assert status["supply"]["voltage_v"] == 16.0 and status["supply"]["stale"] == 1
    assert status["allocator"]["supply_voltage_v"] == 16.0 and status["daemon"]["rebuilds"] == 2
    log = daemon.log_text()
    assert "outside the thrust table" in log and log.count("outside the thrust table") <= 2
