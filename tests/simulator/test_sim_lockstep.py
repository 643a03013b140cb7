"""Lockstep pacing and TIMESYNC, over real UDP: the simulation never runs ahead of its commands.

The peer shares the simulator's event loop, so datagrams sent without awaiting in between wait
at the simulator's socket together, as a fast sender's frames do on a loaded machine.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge import rc_channels_override
from tests.simulator.sim_helpers import PASSTHROUGH, servo_values


async def test_commands_waiting_together_share_one_period_the_last_in_force(
    start_sim: Any,
) -> None:
    sim, peer = await start_sim(lockstep=True, params=PASSTHROUGH)
    for pwm in (1600, 1700, 1800):  # RC 9 drives output 1
        peer.send(rc_channels_override(1, 1, {9: pwm}))
    out = await peer.wait_for("SERVO_OUTPUT_RAW")
    assert servo_values(out)[0] == 1800
    assert out.time_usec == round(sim.output_period_s * 1e6)
    assert sim.counters.rc_overrides == 3 and sim.counters.lockstep_steps == 1
    # contrast: one at a time, each waited for, is one period each
    for pwm in (1600, 1700):
        peer.send(rc_channels_override(1, 1, {9: pwm}))
        out = await peer.wait_for("SERVO_OUTPUT_RAW")
        assert servo_values(out)[0] == pwm
    assert sim.counters.lockstep_steps == 3
    assert out.time_usec == round(3 * sim.output_period_s * 1e6)


async def test_timesync_answers_with_the_simulation_time_and_does_not_advance_it(
    start_sim: Any,
) -> None:
    sim, peer = await start_sim(lockstep=True, params=PASSTHROUGH)
    peer.send(rc_channels_override(1, 1, {9: 1600}))
    await peer.wait_for("SERVO_OUTPUT_RAW")
    peer.send(mavlink2.MAVLink_timesync_message(0, 12345))
    reply = await peer.wait_for("TIMESYNC")
    assert reply.ts1 == 12345 and reply.get_srcComponent() == 1
    assert reply.tc1 == round(sim.output_period_s * 1e9)  # ns, the one period simulated
    assert sim.counters.lockstep_steps == 1
    # an answer (tc1 set) is not a request: no reply; the next request is answered
    peer.send(mavlink2.MAVLink_timesync_message(99, 1))
    peer.send(mavlink2.MAVLink_timesync_message(0, 2))
    assert (await peer.wait_for("TIMESYNC")).ts1 == 2
