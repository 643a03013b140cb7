"""The daemon says what it sees: two ground stations fighting over the sticks (the real process).

The heartbeat loss and return, the refused commands and the hand-over on the failsafe timeout
run on simulated time in tests/service/test_daemon_notices.py; this one stays here for now: on
the virtual-time loop under pytest's faulthandler it stalled until pytest-timeout's alarm."""

from __future__ import annotations

import itertools
import time
from typing import Any

from allocator import Vehicle
from tests.support.harness import OutputRecorder, Pilot
from tests.support.procs import MavPeer, expected_allocation

ARMED: dict[str, Any] = {"arming": {"start_armed": True}, "output": {"rate_hz": 50.0}}


def _texts(gcs: MavPeer, seconds: float) -> list[str]:
    return [str(m.text) for m in gcs.collect(seconds, "STATUSTEXT")]


def _wait_for(out: OutputRecorder, pwm: tuple[int, ...], timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not any(p == pwm for _, p in out.between(0.0, time.monotonic())):
        assert time.monotonic() < deadline, f"never saw {pwm}"
        time.sleep(0.02)


def test_two_pilots_the_active_one_keeps_control(
    start: Any, autopilot: MavPeer, vehicle: Vehicle
) -> None:
    daemon = start({**ARMED, "pilot": {"gcs_system_ids": [255, 254]}})
    astern = tuple(int(p) for p in expected_allocation(vehicle, [-80.0, 0, 0, 0, 0, 0]).pwm_us)
    with (
        MavPeer(system=255, component=190, remote=daemon.gcs_address) as first,
        MavPeer(system=254, component=190, remote=daemon.gcs_address) as second,
        OutputRecorder(autopilot) as out,
        Pilot(second, rate_hz=50.0, x=-800) as second_pilot,
    ):
        _wait_for(out, astern)  # 254 has control
        with Pilot(first, rate_hz=50.0, x=800):  # 255 pushes the other way
            t0 = time.monotonic()
            time.sleep(1.5)
            t1 = time.monotonic()
        texts = _texts(first, 0.3)
        fought = [pwm for _, pwm in out.between(t0, t1)]
        status = daemon.wait_status(lambda s: s["daemon"]["manual_other_pilot"] > 50)
        assert second_pilot.sent > 50
    flips = sum(1 for a, b in itertools.pairwise(fought) if a != b)
    said = [t for t in texts if "ignored" in t]
    print(f"two pilots for 1.5 s: {flips} direction flips, "
          f"{status['daemon']['manual_other_pilot']} frames of the other counted; said {said}")
    assert fought and set(fought) == {astern}  # the pilot in control, only
    assert flips == 0
    assert said == ["Pilot 255/190 ignored: 254/190 in control"]  # once, not per frame
    assert "Pilot 255/190 ignored: 254/190 in control" in daemon.log_text()
