"""The daemon says what it sees, on simulated time: the autopilot going silent and back, the
autopilot refusing our commands, control passing to the other pilot on the failsafe timeout.

The daemon in this process on a virtual-time loop (`tests.support.sim_daemon`), the ArduSub
stand-in's heartbeat and the pilots' streams tasks of the same loop: the heartbeat timeout, the
notices' rate limits and the hand-over of control on the failsafe timeout run on the daemon's
clock, so each moment is checked to a period (a 1 Hz check, a pilot frame), not within the
slack a loaded machine needed against the real process in tests/integration.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from tests.support.procs import MavPeer, expected_allocation
from tests.support.sim_daemon import OutputLog, SimDaemon

ARMED: dict[str, Any] = {"arming": {"start_armed": True}, "output": {"rate_hz": 50.0}}
PILOT_PERIOD_S = 1.0 / 50.0
EXACT_S = 1e-6


def _texts(gcs: MavPeer, seconds: float) -> list[str]:
    return [str(m.text) for m in gcs.collect(seconds, "STATUSTEXT")]


def test_autopilot_heartbeat_loss_and_return_are_said(sim: SimDaemon) -> None:
    daemon = sim.start(ARMED)
    autopilot = sim.autopilot
    gcs = sim.gcs()
    assert autopilot.recv("RC_CHANNELS_OVERRIDE", 3.0) is not None  # it knows where we are
    assert daemon.wait_status(lambda s: s["autopilot"]["heartbeat"] == "ok")
    sim.run_for(1.0)
    autopilot.alive = False  # the autopilot's heartbeats (and answers) stop
    silent_at = sim.now()
    lost = gcs.recv("STATUSTEXT", 6.0, lambda m: "heartbeat lost" in m.text)
    said_after_s = sim.now() - silent_at
    status = daemon.wait_status(lambda s: s["autopilot"]["heartbeat"] == "lost")
    rate = autopilot.outputs.rate_hz(silent_at, sim.now())
    autopilot.alive = True
    back_at = sim.now()
    back = gcs.recv("STATUSTEXT", 3.0, lambda m: "heartbeat back" in m.text)
    back_after_s = sim.now() - back_at
    final = daemon.wait_status(lambda s: s["autopilot"]["heartbeat"] == "ok")
    # timeout 3 s, checked at 1 Hz; the last heartbeat went up to one beat before silent_at
    assert lost is not None and 3.0 - autopilot.heartbeat_s <= said_after_s <= 3.0 + 1.0 + EXACT_S
    assert status["autopilot"]["losses"] == 1 and status["autopilot"]["heartbeat_age_s"] > 3.0
    assert abs(rate - 50.0) <= 1.0  # the output went on, at its rate
    assert back is not None and back_after_s <= 1.0 + EXACT_S  # with the first heartbeat back
    assert final["autopilot"]["losses"] == 1
    log = sim.log_text()
    assert "no autopilot heartbeat" in log and "autopilot heartbeat back" in log


def test_refused_output_commands_are_said_rate_limited(sim: SimDaemon) -> None:
    autopilot = sim.autopilot
    for output in range(1, 7):  # outputs preflight lets DO_SET_SERVO reach (Disabled)
        autopilot.params[f"SERVO{output}_FUNCTION"] = 0
    daemon = sim.start({**ARMED, "output": {"mode": "servo", "rate_hz": 50.0}})
    gcs = sim.gcs()

    pending: list[Any] = []  # what ArduSub has not answered yet

    def refuse_all() -> None:  # ArduSub on an output already in use: FAILED, every time
        for msg in pending:
            autopilot.send(autopilot.mav.command_ack_encode(
                msg.command, mavlink2.MAV_RESULT_FAILED, 0, 0, 1, 191))
        pending.clear()

    autopilot.also_answer = lambda msg: pending.append(msg) \
        if msg.get_type() == "COMMAND_LONG" else None
    with sim.every(0.05, refuse_all):  # answered in batches, 20 times a second
        texts = [t for t in _texts(gcs, 3.0) if "refused" in t]
    autopilot.also_answer = None
    assert daemon.wait_status(lambda s: s["output"]["ack_failures"] > 100)
    assert len(texts) == 1  # once per 5 s, not once per refusal
    assert "DO_SET_SERVO" in texts[0] and "FAILED" in texts[0]


def _wait_for(sim: SimDaemon, out: OutputLog, pwm: tuple[int, ...], timeout_s: float = 5.0) -> None:
    assert sim.run_until(lambda: any(p == pwm for _, p in out.samples), timeout_s), \
        f"never saw {pwm}"


def test_control_passes_once_the_active_pilot_times_out(sim: SimDaemon) -> None:
    sim.start({**ARMED, "pilot": {"gcs_system_ids": [255, 254]}})  # failsafe 1 s
    assert sim.vehicle is not None
    out = sim.autopilot.outputs
    ahead, astern = (
        tuple(int(p) for p in expected_allocation(sim.vehicle, [x, 0, 0, 0, 0, 0]).pwm_us)
        for x in (80.0, -80.0)
    )
    first = sim.gcs(255, hello=False)
    second = sim.gcs(254, hello=False)
    second_pilot = sim.pilot(second, rate_hz=50.0, x=-800).__enter__()
    _wait_for(sim, out, astern)  # 254 has control
    with sim.pilot(first, rate_hz=50.0, x=800):
        sim.run_for(0.3)
        second_pilot.__exit__(None, None, None)  # 254 lets go; 255 keeps sending
        stopped_at = sim.now()
        sim.run_for(2.0)
        after = out.between(stopped_at, sim.now())
        texts = _texts(first, 0.3)
    took = [t for t, pwm in after if pwm == ahead]
    assert took, "the remaining pilot never got control"
    # once the other's input timed out (1 s after its last frame, up to a pilot period before
    # stopped_at), with the next frame of the remaining pilot
    assert 1.0 - PILOT_PERIOD_S - EXACT_S <= took[0] - stopped_at <= 1.0 + PILOT_PERIOD_S + EXACT_S
    assert all(pwm == ahead for t, pwm in after if t >= took[0])
    assert "Pilot 255/190 in control" in texts
