"""The parameter protocol never holds up the thrust path.

* A PARAM_SET storm (500 sets in 1 s over 8 parameters: a ground station loading a parameter
  file, or a hostile one) while the pilot flies at 50 Hz: every set answered, the file holding
  the last values, no pilot frame lost, a stick step at the autopilot within 0.1 s, the output
  rate held.
* A PARAM_REQUEST_LIST flood from an allowed ground-station id (one 10-byte request asks for
  the whole list): the pilot's frames still get through (>= 99 %), no failsafe, and the lists
  go to the requester only, a few per second.

The 8 parameters of the storm do not change the pilot's output at full stick (the stick is on
x only; deadzone and expo leave a full stick full), so every output is the pilot's command.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from allocator import Vehicle
from tests.support.harness import OutputRecorder, Pilot
from tests.support.procs import REPO_ROOT, MavPeer, expected_allocation

# the daemon's output rate in real time, beside floods: measured with no other test beside it
pytestmark = pytest.mark.alone

STORM_SETS = 500
STORM_S = 1.0
STORM_NAMES = (
    "SCALE_Y", "SCALE_Z", "SCALE_K", "SCALE_M", "SCALE_N", "PILOT_DZ", "PILOT_EXPO", "FS_TIMEOUT",
)  # fmt: skip
PILOT_HZ = 50.0
FLOOD_S = 3.0
FLOOD_RATE_HZ = 10_000.0
SENDER = Path(__file__).with_name("flood_sender.py")


def _storm_value(name: str, k: int) -> float:
    """Distinct, float32-exact, in range, never the default at the end of the storm."""
    if name == "FS_TIMEOUT":
        return 1.0 + (k % 512) / 1024
    if name == "PILOT_DZ":
        return (k % 400) / 1024
    return (k % 1024) / 1024


def _pwm(vehicle: Vehicle, x_n: float) -> tuple[int, ...]:
    return tuple(int(p) for p in expected_allocation(vehicle, [x_n, 0, 0, 0, 0, 0]).pwm_us)


def _collect_param_values(gcs: MavPeer, want: int, until_s: float, into: list[Any]) -> None:
    while len(into) < want and time.monotonic() < until_s:
        into += gcs.collect(0.05, "PARAM_VALUE")


def _armed_with_params(start: Any, tmp_path: Path) -> tuple[Any, Path]:
    params = tmp_path / "params.json"
    daemon = start(
        {
            "arming": {"start_armed": True},
            "output": {"rate_hz": 50.0},
            "parameters": {"file": str(params)},
        }
    )
    return daemon, params


@pytest.mark.timeout(60)
def test_param_set_storm_while_the_pilot_flies(
    start: Any, autopilot: MavPeer, tmp_path: Path, vehicle: Vehicle
) -> None:
    daemon, params = _armed_with_params(start, tmp_path)
    forward, reverse = _pwm(vehicle, 100.0), _pwm(vehicle, -100.0)
    sets = [(STORM_NAMES[i % 8], _storm_value(STORM_NAMES[i % 8], i)) for i in range(STORM_SETS)]
    last = dict(sets)
    answers: list[Any] = []
    with (
        MavPeer(system=255, component=190, remote=daemon.gcs_address) as pilot_peer,
        MavPeer(system=255, component=190, remote=daemon.gcs_address) as gcs,
        OutputRecorder(autopilot) as out,
    ):
        with Pilot(pilot_peer, rate_hz=PILOT_HZ, x=1000) as pilot:
            daemon.wait_status(lambda s: not s["failsafe"])
            time.sleep(0.5)
            listener = threading.Thread(
                target=_collect_param_values,
                args=(gcs, STORM_SETS, time.monotonic() + STORM_S + 5.0, answers),
            )
            listener.start()
            t0 = time.monotonic()
            step_s = 0.0
            for i, (name, value) in enumerate(sets):
                ahead_s = t0 + i * STORM_S / STORM_SETS - time.monotonic()
                if ahead_s > 0:
                    time.sleep(ahead_s)
                gcs.send(gcs.mav.param_set_encode(1, 191, name.encode(), value, 9))
                if i == STORM_SETS // 2:
                    pilot.x, step_s = -1000, time.monotonic()
            t1 = time.monotonic()
            listener.join()
            time.sleep(0.2)
        time.sleep(1.2)  # one more status write after the pilot's last frame
        status = daemon.status()
    storm = out.between(t0, t1)
    rate_hz, gap_s = len(storm) / (t1 - t0), out.max_gap_s(t0, t1)
    reached = [t for t, pwm in out.between(step_s, t1 + 5.0) if pwm == reverse]
    step_delay_s = reached[0] - step_s if reached else float("inf")
    stored = json.loads(params.read_text())
    persisted = sum(1 for name, value in last.items() if stored.get(name) == value)
    lost = pilot.sent - status["daemon"]["manual_control"]
    print(
        f"storm: {STORM_SETS} sets in {t1 - t0:.2f} s; answered {len(answers)}; last values "
        f"persisted {persisted}/{len(last)}; output {rate_hz:.1f} Hz, longest gap "
        f"{gap_s * 1000:.0f} ms; pilot frames lost {lost} of {pilot.sent}; stick step reached "
        f"the autopilot after {step_delay_s * 1000:.0f} ms"
    )
    assert len(answers) == STORM_SETS
    assert persisted == len(last), (stored, last)
    assert status["params"]["sets_accepted"] == STORM_SETS
    assert lost == 0 and status["daemon"]["stale_input"] == 0
    assert step_delay_s <= 0.1
    assert rate_hz >= 0.9 * 50.0 and gap_s < 0.1
    assert {pwm for _, pwm in storm} <= {forward, reverse}


@pytest.mark.timeout(60)
def test_param_list_flood_does_not_starve_the_pilot(
    start: Any, autopilot: MavPeer, tmp_path: Path
) -> None:
    daemon, _ = _armed_with_params(start, tmp_path)
    with (
        MavPeer(system=255, component=190, remote=daemon.gcs_address) as pilot_peer,
        Pilot(pilot_peer, rate_hz=PILOT_HZ, x=600) as pilot,
    ):
        before = daemon.wait_status(lambda s: not s["failsafe"])
        start_at = time.monotonic() + 0.5
        argv = [
            sys.executable, str(SENDER), "--port", str(daemon.gcs_address[1]),
            "--rate", str(FLOOD_RATE_HZ / 2), "--duration", str(FLOOD_S),
            "--start-at", str(start_at), "--kind", "param-list",
        ]  # fmt: skip
        senders = [
            subprocess.Popen(argv, cwd=REPO_ROOT, stdout=subprocess.PIPE, text=True)
            for _ in range(2)
        ]
        time.sleep(max(0.0, start_at - time.monotonic()))
        sent_before = pilot.sent
        reports = [json.loads(p.communicate(timeout=30)[0]) for p in senders]
        sent_during = pilot.sent - sent_before
        # everything the pilot's socket got meanwhile: the lists were not for it
        pilot_values = len(pilot_peer.collect(0.5, "PARAM_VALUE"))
    time.sleep(1.0)
    after = daemon.status()
    lost = pilot.sent - after["daemon"]["manual_control"]
    delivered = 1.0 - lost / sent_during
    offered = sum(r["sent"] for r in reports)
    failsafes = after["daemon"]["failsafe_events"] - before["daemon"]["failsafe_events"]
    print(
        f"list flood: {offered} PARAM_REQUEST_LIST in {FLOOD_S:.0f} s; lists sent "
        f"{after['params'].get('lists_sent')}, refused {after['params'].get('lists_refused')}; "
        f"pilot frames during the flood {sent_during}, lost {lost} "
        f"({100 * delivered:.1f} % delivered); failsafes {failsafes}; PARAM_VALUEs at the "
        f"pilot's socket {pilot_values}"
    )
    assert offered > 0.5 * FLOOD_RATE_HZ * FLOOD_S
    assert delivered >= 0.99
    assert failsafes == 0 and not after["failsafe"]
    assert pilot_values == 0  # replies go to the requester only
    # one list in flight per requester, a few per second in all
    assert after["params"]["lists_sent"] <= 2 * FLOOD_S + 4
    assert after["params"]["lists_refused"] >= 0.9 * after["params"]["list_requests"]
