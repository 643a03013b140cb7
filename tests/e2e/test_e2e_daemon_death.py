"""SIGKILL of the daemon at full up-thrust with the passthrough set-up: what the thrusters get.

ArduSub (simulated as strict as ArduSub, real time) with SERVOn_FUNCTION = RCIN9..14, the
daemon in output mode rc_override sending as ArduSub's MAV_GCS_SYSID. Nothing on the autopilot
stops the thrusters: with no RC receiver (a BlueROV2) the last override is held long after
RC_OVERRIDE_TIME; with a receiver reporting neutral, neutral comes RC_OVERRIDE_TIME after the
last frame. This is the residual
risk of the passthrough set-up (ardusub-companion.md §2) that the autopilot script removes.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
import yaml

from allocator import Vehicle
from demo.stack import DEFAULT_SIM_CONFIG, LoopbackStack
from service.config.daemon_config import OutputMode
from tests.e2e.e2e_helpers import arm, fly

OVERRIDE_TIME_S = 1.0
UP = (0, 0, 1000, 0)  # full up: the vertical thrusters saturate


def _verticals(msg: object, vehicle: Vehicle) -> list[int]:
    return [int(getattr(msg, f"servo{t.channel}_raw")) for t in vehicle.thrusters
            if abs(t.d_b[2]) > 0.9]


@pytest.mark.parametrize("receiver", ["none", "neutral"])
def test_sigkill_leaves_the_passthrough_outputs_to_the_autopilot(
    start_stack, gcs_for, sim_peer_for, vehicle: Vehicle, receiver: str, tmp_path: Path
) -> None:
    sim_config = tmp_path / "sim.yaml"  # the shipped one with the simulated RC receiver
    raw = yaml.safe_load(DEFAULT_SIM_CONFIG.read_text())
    raw["autopilot"] = {"rc_receiver": receiver}
    sim_config.write_text(yaml.safe_dump(raw))
    stack: LoopbackStack = start_stack(
        output_mode=OutputMode.RC_OVERRIDE, output_rate_hz=50.0, failsafe_timeout_s=3.0,
        sim_config_path=sim_config, sim_params={"RC_OVERRIDE_TIME": OVERRIDE_TIME_S})
    gcs = gcs_for(stack)
    sim = sim_peer_for(stack)
    arm(gcs)
    fly(gcs, vehicle.n_thrusters, UP, 1.0)
    sim.drain()
    driven = sim.recv("SERVO_OUTPUT_RAW", 2.0)
    assert driven is not None
    up = _verticals(driven, vehicle)
    assert all(abs(v - vehicle.pwm_neutral_us) > 200 for v in up), up
    stack.stop_daemon(signal.SIGKILL)
    killed_at = time.monotonic()
    last = None
    neutral_at = None
    while time.monotonic() - killed_at < OVERRIDE_TIME_S + 2.0:
        msg = sim.recv("SERVO_OUTPUT_RAW", 0.2)
        if msg is None:
            continue
        last = msg
        if neutral_at is None and _verticals(msg, vehicle) == [1500] * len(up):
            neutral_at = time.monotonic()
    assert last is not None
    if receiver == "none":
        # held: still at full thrust 3 s after the kill, 2 s past RC_OVERRIDE_TIME
        assert _verticals(last, vehicle) == up and neutral_at is None
    else:
        assert neutral_at is not None
        after_s = neutral_at - killed_at
        print(f"neutral {after_s:.2f} s after SIGKILL (RC_OVERRIDE_TIME {OVERRIDE_TIME_S} s)")
        assert OVERRIDE_TIME_S - 0.3 <= after_s <= OVERRIDE_TIME_S + 0.5
