"""The modelled rovalloc.lua contract (docs/autopilot-script.md) over UDP, lockstep.

The daemon's side is a pymavlink peer with the daemon's ids (system 1, component 191) sending
RC_CHANNELS_OVERRIDE with chanN = PWM of servo output N. ArduSub keeps its own set-up
(SERVO1..6_FUNCTION = Motor1..6, MAV_GCS_SYSID = 255); only SCR_ENABLE and the script change.
Simulation time passes without frames through DO_SET_SERVO on output 9 (Disabled), which
ArduSub accepts and which advances the lockstep simulation one 40 ms period.
"""

from __future__ import annotations

import asyncio
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge import do_set_servo
from tests.simulator.sim_helpers import PASSTHROUGH, GcsPeer, servo_values, text_of

SCRIPT = {"SCR_ENABLE": 1}
PERIOD_S = 0.04  # the shipped config's 25 Hz output period


def frame(peer: GcsPeer, values: dict[int, int], target: tuple[int, int] = (1, 1)) -> None:
    fields = [values.get(n, 0xFFFF if n <= 8 else 0) for n in range(1, 19)]
    peer.send(mavlink2.MAVLink_rc_channels_override_message(*target, *fields))


async def outputs(peer: GcsPeer) -> list[int]:
    return servo_values(await peer.wait_for("SERVO_OUTPUT_RAW"))[:6]


async def tick(peer: GcsPeer, periods: int) -> list[int]:
    out: list[int] = []
    for _ in range(periods):
        peer.send(do_set_servo(1, 1, 9, 1000))
        out = await outputs(peer)
    return out


async def script_sim(start_sim: Any, peer_for: Any, **options: Any) -> tuple[Any, GcsPeer,
                                                                                GcsPeer]:
    params = {**SCRIPT, **options.pop("params", {})}
    sim, gcs = await start_sim(lockstep=True, script_installed=True, params=params, **options)
    return sim, gcs, peer_for(sim, 1, 191)


DRIVE = {1: 1600, 2: 1400, 3: 1650, 4: 1350, 5: 1700, 6: 1300}


@pytest.mark.parametrize("armed", [False, True])
async def test_frames_of_ours_drive_the_motor_outputs_armed_or_not(
    start_sim: Any, peer_for: Any, armed: bool
) -> None:
    sim, gcs, daemon = await script_sim(start_sim, peer_for, start_armed=armed)
    assert await outputs_after(daemon, gcs, DRIVE) == list(DRIVE.values())
    assert sim.ardusub.armed is armed
    assert sim.ardusub_parts.script.counters.applied == 1 and sim.counters.rc_overrides == 1
    assert sim.ardusub.counters.rc_overrides == 0  # ArduSub's C++ ignores system 1


async def outputs_after(daemon: GcsPeer, gcs: GcsPeer, values: dict[int, int]) -> list[int]:
    frame(daemon, values)
    return await outputs(gcs)


@pytest.mark.parametrize(
    ("options", "why"),
    [({"params": {"SCR_ENABLE": 0}}, "not enabled"),
     ({"script_installed": False}, "not installed")],
)
async def test_the_script_runs_only_when_enabled_and_installed(
    start_sim: Any, peer_for: Any, options: dict[str, Any], why: str
) -> None:
    params = {**SCRIPT, **options.pop("params", {})}
    installed = options.pop("script_installed", True)
    sim, gcs = await start_sim(lockstep=True, script_installed=installed, params=params)
    daemon = peer_for(sim, 1, 191)
    frame(daemon, DRIVE)
    frame(gcs, {})  # an (empty) frame ArduSub takes, so that the simulation steps once
    assert await outputs(gcs) == [1500] * 6, why
    store = sim.ardusub_parts.params
    assert "RVA_HOLD_MS" not in store and not sim.ardusub_parts.script.running


async def test_parameters_appear_while_it_runs(start_sim: Any, peer_for: Any) -> None:
    sim, gcs, _ = await script_sim(start_sim, peer_for, script_version=3.0)
    gcs.send(mavlink2.MAVLink_param_request_read_message(1, 1, b"RVA_VER", -1))
    ver = await gcs.wait_for("PARAM_VALUE")
    assert ver.param_value == 3.0 and ver.param_type == mavlink2.MAV_PARAM_TYPE_REAL32
    store = sim.ardusub_parts.params
    present = {n: store.get(n) for n in store.names if n.startswith("RVA_") and n != "RVA_VER"}
    assert present == {"RVA_SYSID": 0, "RVA_COMPID": 191, "RVA_HOLD_MS": 200,
                       "RVA_FALLBACK": 0, "RVA_PWM_MIN": 1100, "RVA_PWM_MAX": 1900,
                       "RVA_NEUTRAL": 1500, "RVA_OUT_MASK": 63}


@pytest.mark.parametrize("fallback", [0, 1])
async def test_expiry_after_the_hold_then_the_fallback(
    start_sim: Any, peer_for: Any, fallback: int
) -> None:
    _, gcs, daemon = await script_sim(start_sim, peer_for, start_armed=True,
                                      params={"RVA_FALLBACK": fallback, "FS_PILOT_INPUT": 0})
    # the pilot holds the sticks forward at ArduSub: its mixer gives 1380 1380 1620 1620
    gcs.send(mavlink2.MAVLink_manual_control_message(1, 600, 0, 500, 0, 0))
    assert await outputs(gcs) == [1380, 1380, 1620, 1620, 1500, 1500]
    assert await outputs_after(daemon, gcs, DRIVE) == list(DRIVE.values())
    # RVA_HOLD_MS 200 = 5 periods: held for 4 more, then the fallback
    assert await tick(gcs, 4) == list(DRIVE.values())
    after = await tick(gcs, 1)
    assert after == ([1500] * 6 if fallback == 0 else [1380, 1380, 1620, 1620, 1500, 1500])
    assert await tick(gcs, 10) == after  # neutral is refreshed; ArduSub keeps its outputs
    lapsed = [t for t in gcs.texts() if "lapsed" in t]
    assert lapsed == [f"rovalloc: commands lapsed: {'neutral' if fallback == 0 else 'ArduSub'}"]
    assert (await outputs_after(daemon, gcs, {1: 1550}))[0] == 1550  # resumed
    assert "rovalloc: commands resumed" in gcs.texts()


async def test_nothing_is_written_before_the_first_valid_frame(
    start_sim: Any, peer_for: Any
) -> None:
    sim, gcs, daemon = await script_sim(start_sim, peer_for)
    assert await tick(gcs, 10) == [1500] * 6  # ArduSub alone (disarmed: 1500)
    assert not any(sim.ardusub.servos.held(n, sim.simulation.time_s) for n in range(1, 17))
    frame(daemon, {2: 1700})  # drives output 2 only
    assert await outputs(gcs) == [1500, 1700, 1500, 1500, 1500, 1500]
    await tick(gcs, 10)  # lapsed, neutral: only the output it drove is held by the script
    now = sim.simulation.time_s
    assert [sim.ardusub.servos.held(n, now) for n in range(1, 7)] == [False, True, False,
                                                                       False, False, False]
    assert "rovalloc: commands from 1/191" in gcs.texts()


@pytest.mark.parametrize(
    ("params", "source", "taken"),
    [({}, (1, 191), True), ({}, (1, 190), False), ({}, (255, 191), False),
     ({"RVA_SYSID": 5}, (5, 191), True), ({"RVA_SYSID": 5}, (1, 191), False),
     ({"RVA_COMPID": 42}, (1, 42), True)],
)
async def test_only_the_configured_sender_is_heard(
    start_sim: Any, peer_for: Any, params: dict[str, float], source: tuple[int, int],
    taken: bool
) -> None:
    sim, gcs, _ = await script_sim(start_sim, peer_for, params=params)
    sender = peer_for(sim, *source)
    frame(sender, {1: 1600})
    # ArduSub takes this one from 255 in any case; the two wait at the socket together and
    # share one period
    frame(gcs, {})
    assert (await outputs(gcs))[0] == (1600 if taken else 1500)
    counters = sim.ardusub_parts.script.counters
    assert (counters.applied, counters.ignored) == ((1, 1) if taken else (0, 2))


@pytest.mark.parametrize(
    ("values", "target", "reason"),
    [({1: 1600, 2: 1950}, (1, 1), "chan2 1950 outside 1100..1900"),
     ({1: 1600, 7: 1500}, (1, 1), "chan7 not in RVA_OUT_MASK 63"),
     ({1: 1600, 17: 1500}, (1, 1), "chan17 must be 0 or 65535"),
     ({1: 1600}, (0, 1), "target 0/1, not 1/1"),
     ({1: 1600}, (1, 0), None)],  # component 0 or 1: accepted
)
async def test_bad_frames_are_refused_whole(
    start_sim: Any, peer_for: Any, values: dict[int, int], target: tuple[int, int],
    reason: str | None
) -> None:
    sim, gcs, daemon = await script_sim(start_sim, peer_for)
    frame(daemon, values, target)
    frame(gcs, {})  # one period for the two (they wait at the socket together)
    assert (await outputs(gcs))[0] == (1500 if reason else 1600)  # nothing of it applied
    assert sim.ardusub_parts.script.counters.refused == (1 if reason else 0)
    if reason:
        assert f"rovalloc: refused: {reason}" in gcs.texts()


async def test_refusals_are_said_at_most_once_a_second(start_sim: Any, peer_for: Any) -> None:
    sim, gcs, daemon = await script_sim(start_sim, peer_for)
    for _ in range(30):  # 1.2 s of simulation time, a refused frame every period
        frame(daemon, {1: 2000})
        await tick(gcs, 1)
    refusals = [t for t in gcs.texts() if "refused" in t]
    assert len(refusals) == 2 and sim.ardusub_parts.script.counters.refused == 30


async def test_counts_are_reported_once_a_second(start_sim: Any, peer_for: Any) -> None:
    _, gcs, daemon = await script_sim(start_sim, peer_for)
    for k in range(60):  # 2.4 s: applied frames, one refused in three
        frame(daemon, {1: 2000} if k % 3 == 0 else {1: 1600})
        if k % 3 == 0:
            await tick(gcs, 1)
        else:
            await outputs(gcs)
    named = [(text_of(m), m.value) for m in gcs.received if m.get_type() == "NAMED_VALUE_FLOAT"]
    assert [n for n, _ in named] == ["RVA_RX", "RVA_BAD", "RVA_RX", "RVA_BAD"]
    rx, bad = named[-2][1], named[-1][1]
    assert 0 < bad < rx <= 40 and rx + bad <= 60


async def test_holds_do_not_reach_passthrough_outputs(start_sim: Any, peer_for: Any) -> None:
    sim, gcs, daemon = await script_sim(start_sim, peer_for, params=PASSTHROUGH)
    assert await outputs_after(daemon, gcs, DRIVE) == [0] * 6  # RCIN9..14: no input, no pulse
    assert sim.ardusub_parts.script.counters.applied == 1


async def test_a_reboot_starts_the_script_once_enabled(start_sim: Any, peer_for: Any) -> None:
    sim, gcs = await start_sim(lockstep=True, script_installed=True, start_armed=False)
    assert not sim.ardusub_parts.script.running
    gcs.send(mavlink2.MAVLink_param_set_message(1, 1, b"SCR_ENABLE", 1,
                                                mavlink2.MAV_PARAM_TYPE_INT8))
    await gcs.wait_for("PARAM_VALUE")
    assert not sim.ardusub_parts.script.running  # boot-time parameter: not yet
    gcs.send(mavlink2.MAVLink_command_long_message(
        1, 1, mavlink2.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0, 1, 0, 0, 0, 0, 0, 0))
    await gcs.wait_for("COMMAND_ACK")
    await gcs.collect(0.2)
    assert sim.ardusub_parts.script.running and "rovalloc.lua 1 running" in gcs.texts()
    daemon = peer_for(sim, 1, 191)
    assert await outputs_after(daemon, gcs, {1: 1650}) == [1650, 1500, 1500, 1500, 1500, 1500]


async def test_sender_stops_at_full_thrust_neutral_within_the_hold_real_time(
    start_sim: Any, peer_for: Any
) -> None:
    # real time, the daemon's 50 Hz: its frames stop (as at a SIGKILL) → neutral within the hold
    sim, gcs = await start_sim(script_installed=True, params=SCRIPT, start_armed=True)
    daemon = peer_for(sim, 1, 191)
    for _ in range(50):  # 1 s of full up-thrust on the verticals
        frame(daemon, {5: 1100, 6: 1100})
        await asyncio.sleep(0.02)
    loop = asyncio.get_running_loop()
    stopped_at, stopped_sim_s = loop.time(), sim.simulation.time_s  # the last frame is in
    await gcs.wait_for("SERVO_OUTPUT_RAW", lambda m: (m.servo5_raw, m.servo6_raw) == (1100, 1100))
    neutral = await gcs.wait_for("SERVO_OUTPUT_RAW",
                                 lambda m: (m.servo5_raw, m.servo6_raw) == (1500, 1500))
    wall_s = loop.time() - stopped_at
    sim_s = neutral.time_usec / 1e6 - stopped_sim_s
    print(f"neutral {wall_s:.3f} s (wall), {sim_s:.3f} s (simulation) after the last frame")
    assert 0.2 - 0.1 <= wall_s <= 0.5  # the hold, not sooner (wall clock: loose on a loaded host)
    assert 0.2 - 0.02 - PERIOD_S <= sim_s <= 0.2 + PERIOD_S + 1e-6
