"""Against the simulator's ArduSub flavour (as strict as ArduSub), over real UDP:

- a set-up that cannot work is refused at arming, the reason in COMMAND_ACK + STATUSTEXT, and
  nothing thrusts;
- servo mode never sends DO_SET_SERVO to a Motor output (the simulator counts what it got);
- SIGKILL of the daemon in script mode: every thruster output neutral within 0.5 s of simulation
  time (measured and printed), and each `autopilot.fallback` setting does what it says when the
  pilot's sticks still reach ArduSub (as behind a router);
- SIGKILL in rc_override passthrough: the outputs are held (the documented residual risk).

Real time (lockstep cannot run on once the daemon is dead): the simulator's SERVO_OUTPUT_RAW
(25 Hz, stamped with simulation time) read by a direct peer of the simulator.
"""

from __future__ import annotations

import ast
import os
import signal
import time
from typing import Any

import pytest

from allocator import Vehicle
from demo.stack import LoopbackStack
from service.config.daemon_config import OutputMode
from tests.e2e.e2e_helpers import ARM_DISARM, DAEMON_COMPONENT, arm
from tests.support.procs import MavPeer, statustexts

MOTORS = {f"SERVO{n}_FUNCTION": 32.0 + n for n in range(1, 7)}  # ArduSub's own Motor1..6
NEUTRAL_BOUND_S = 0.5


def _pwm(msg: Any, vehicle: Vehicle) -> list[int]:
    return [int(getattr(msg, f"servo{t.channel}_raw")) for t in vehicle.thrusters]


def _sim_counters(stack: LoopbackStack) -> dict[str, int]:
    """The simulator's counters from its exit log line (log level INFO)."""
    stack.stop()
    for line in stack.sim_log.read_text().splitlines():
        if "sim: stopped; counters " in line:
            counters: dict[str, int] = ast.literal_eval(line.split("counters ", 1)[1])
            return counters
    raise AssertionError(f"no counters line:\n{stack.log_tail(stack.sim_log)}")


@pytest.mark.parametrize(
    ("options", "reason"),
    [
        # rc_override on a stock ArduSub: the outputs are Motor outputs, RC 9-14 drive nothing
        ({"output_mode": OutputMode.RC_OVERRIDE, "sim_params": MOTORS}, "SERVO1_FUNCTION is 33"),
        # overrides sent as system 1 while ArduSub listens to 255: every one dropped
        ({"output_mode": OutputMode.RC_OVERRIDE,
          "daemon_overrides": {"output": {"source_system": 1}}}, "MAV_GCS_SYSID is 255"),
        ({"sim_script_installed": False}, "rovalloc.lua is not running"),
        ({"sim_params": {"RVA_HOLD_MS": 50.0}}, "RVA_HOLD_MS is 50"),
    ],
    ids=["rc_override-motor-outputs", "gcs-sysid-mismatch", "script-not-installed",
         "hold-too-short"],
)
def test_setup_that_cannot_work_is_refused_at_arming(start_stack, gcs_for, sim_peer_for,
                                                     vehicle: Vehicle, options: dict[str, Any],
                                                     reason: str) -> None:
    stack: LoopbackStack = start_stack(**options)
    assert stack.status()["preflight"]["state"] == "refused", stack.status()["preflight"]
    gcs = gcs_for(stack)
    sim = sim_peer_for(stack)
    gcs.drain()
    gcs.send(gcs.mav.command_long_encode(1, DAEMON_COMPONENT, ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    msgs = gcs.collect(1.5)
    acks = [m for m in msgs if m.get_type() == "COMMAND_ACK" and m.command == ARM_DISARM]
    assert acks and acks[0].result == 2, acks  # MAV_RESULT_DENIED
    refusals = [t for t in statustexts(msgs) if t.startswith("Arming refused")]
    assert refusals and reason in refusals[0], statustexts(msgs)
    print(f"refused: {refusals[0]}")
    # and nothing reaches a thruster, whatever the sticks say
    for _ in range(10):
        gcs.send(gcs.mav.manual_control_encode(1, 800, 0, 900, 300, 0))
        time.sleep(0.03)
    sim.drain()
    seen = [_pwm(m, vehicle) for m in sim.collect(0.5, "SERVO_OUTPUT_RAW")]
    assert seen and all(p in (0, 1500) for pwm in seen for p in pwm), seen[-1]
    assert stack.status()["armed"] is False


def test_servo_mode_never_commands_a_motor_output(start_stack, gcs_for,
                                                  vehicle: Vehicle) -> None:
    stack: LoopbackStack = start_stack(output_mode=OutputMode.SERVO, sim_params=MOTORS,
                                       log_level="INFO")
    status = stack.status()
    assert status["preflight"]["state"] == "refused" and status["autopilot"]["servo_allowed"] == []
    gcs = gcs_for(stack)
    for _ in range(20):
        gcs.send(gcs.mav.manual_control_encode(1, 600, 0, 500, 0, 0))
        time.sleep(0.05)
    texts = statustexts(gcs.collect(0.5))
    assert not [t for t in texts if "already in use" in t], texts
    counters = _sim_counters(stack)
    print(f"simulator counters: {counters}")
    assert counters["servo_commands"] == 0 and counters["rejected"] == 0
    assert counters["manual_controls"] > 0  # the pilot's MANUAL_CONTROL did reach ArduSub


def _drive_until(gcs: MavPeer, sim: MavPeer, vehicle: Vehicle, sticks: tuple[int, int, int, int],
                 driven: Any, timeout_s: float = 5.0) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        gcs.send(gcs.mav.manual_control_encode(1, *sticks, 0))
        msg = sim.recv("SERVO_OUTPUT_RAW", 0.05)
        if msg is not None and driven(_pwm(msg, vehicle)):
            return msg
    raise AssertionError("the thrusters were never driven")


def _kill_daemon(stack: LoopbackStack, sim: MavPeer) -> tuple[float, int]:
    """SIGKILL the daemon; (wall time, simulation time µs of the last output seen before)."""
    sim.drain()
    last = sim.recv("SERVO_OUTPUT_RAW", 1.0)
    assert last is not None and stack.daemon is not None
    os.kill(stack.daemon.pid, signal.SIGKILL)
    killed = time.monotonic()
    stack.daemon.wait(5.0)
    return killed, int(last.time_usec)


@pytest.mark.parametrize("fallback", ["neutral", "autopilot"])
def test_sigkill_in_script_mode(start_stack, gcs_for, sim_peer_for, vehicle: Vehicle,
                                fallback: str) -> None:
    stack: LoopbackStack = start_stack(daemon_overrides={"autopilot": {"fallback": fallback}})
    assert stack.status()["preflight"]["state"] == "passed", stack.status()["preflight"]
    gcs = gcs_for(stack)
    sim = sim_peer_for(stack)
    arm(gcs)
    # one action armed both: the simulated ArduSub says so in its HEARTBEAT. The pilot holds the
    # sticks centred meanwhile, as a ground station with a joystick does: an ArduSub that hears
    # no pilot for FS_PILOT_TIMEOUT (3 s, counted from its boot) disarms (FS_PILOT_INPUT 2)
    beat, deadline = None, time.monotonic() + 6.0
    while beat is None and time.monotonic() < deadline:
        gcs.send(gcs.mav.manual_control_encode(1, 0, 0, 500, 0, 0))
        beat = sim.recv("HEARTBEAT", 0.05,
                        lambda m: m.get_srcComponent() == 1 and m.base_mode & 128)
    assert beat is not None, stack.log_tail(stack.daemon_log)
    neutral = [vehicle.pwm_neutral_us] * vehicle.n_thrusters
    up = _drive_until(gcs, sim, vehicle, (0, 0, 1000, 0), lambda p: p[4] < 1300 and p[5] < 1300)
    print(f"full up-thrust: {_pwm(up, vehicle)}")
    killed, killed_us = _kill_daemon(stack, sim)
    # from now on the pilot's sticks reach ArduSub directly (as a MAVLink router would deliver
    # them): forward; ArduSub's mixer would make 1, 2 < 1500 < 3, 4 of it
    forward = (600, 0, 500, 0)

    def ardusub_mixing(pwm: list[int]) -> bool:
        return pwm[0] < 1500 < pwm[2] and pwm[1] < 1500 < pwm[3] and pwm[4:] == [1500, 1500]

    wanted = (lambda p: p == neutral) if fallback == "neutral" else ardusub_mixing
    reached: Any = None
    samples: list[tuple[int, list[int]]] = []
    while reached is None and time.monotonic() - killed < 3.0:
        sim.send(sim.mav.manual_control_encode(1, *forward, 0))
        msg = sim.recv("SERVO_OUTPUT_RAW", 0.05)
        if msg is not None:
            samples.append((int(msg.time_usec), _pwm(msg, vehicle)))
            if wanted(samples[-1][1]):
                reached = msg
    assert reached is not None, samples[-5:]
    delay_s = (int(reached.time_usec) - killed_us) / 1e6
    print(f"SIGKILL at full up-thrust, fallback {fallback}: outputs {_pwm(reached, vehicle)} "
          f"{delay_s:.3f} s of simulation time after the last output seen before the kill "
          f"({time.monotonic() - killed:.3f} s wall clock)")
    assert delay_s <= NEUTRAL_BOUND_S
    # and it stays so while the pilot's live sticks keep reaching ArduSub, which is armed
    later = []
    for _ in range(20):
        sim.send(sim.mav.manual_control_encode(1, *forward, 0))
        msg = sim.recv("SERVO_OUTPUT_RAW", 0.05)
        if msg is not None:
            later.append(_pwm(msg, vehicle))
    assert later and all(wanted(p) for p in later), later
    beat = sim.recv("HEARTBEAT", 2.0, lambda m: m.get_srcComponent() == 1)
    assert beat is not None and beat.base_mode & 128  # ArduSub still armed


def test_sigkill_in_rc_override_passthrough_holds_the_outputs(start_stack, gcs_for,
                                                              sim_peer_for,
                                                              vehicle: Vehicle) -> None:
    """The residual risk of passthrough, asserted: nothing on the autopilot stops the thrust."""
    stack: LoopbackStack = start_stack(output_mode=OutputMode.RC_OVERRIDE)
    status = stack.status()
    assert status["preflight"]["state"] == "passed", status["preflight"]
    assert status["autopilot"]["source_system"] == 255  # ArduSub's MAV_GCS_SYSID, read
    gcs = gcs_for(stack)
    sim = sim_peer_for(stack)
    arm(gcs)
    up = _drive_until(gcs, sim, vehicle, (0, 0, 1000, 0), lambda p: p[4] < 1300 and p[5] < 1300)
    held = _pwm(up, vehicle)
    killed, _ = _kill_daemon(stack, sim)
    watched = []
    while time.monotonic() - killed < 4.0:  # past RC_OVERRIDE_TIME; no RC receiver
        msg = sim.recv("SERVO_OUTPUT_RAW", 0.1)
        if msg is not None:
            watched.append(_pwm(msg, vehicle))
    print(f"SIGKILL in rc_override: outputs {held} held for the {len(watched)} samples of the "
          f"{time.monotonic() - killed:.1f} s watched")
    assert len(watched) > 50 and all(p == held for p in watched), watched[-3:]
