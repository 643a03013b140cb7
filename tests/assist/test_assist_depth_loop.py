"""DEPTH HOLD in closed loop on the simulator (positively buoyant BlueROV2, real allocator)."""

from __future__ import annotations

import numpy as np
import pytest

from service.assist import (
    NO_SATURATION,
    AssistMode,
    ModeChange,
    SaturationFeedback,
    blocked_directions,
    subsystem_of_dof,
)
from tests.assist.assist_loop import ClosedLoop, step_metrics

TARGET_M = 2.5


@pytest.fixture
def holding() -> ClosedLoop:
    """Depth hold engaged at 2 m, then commanded 0.5 m deeper and settled there."""
    return _holding(ClosedLoop())


@pytest.fixture
def holding_shared() -> ClosedLoop:
    """As ``holding``, the corrections sharing the pilot's common scale (no priority): the
    allocation then scales them away whenever the pilot saturates, which is what the
    anti-windup must see (with the priority it sees it only once the corrections themselves
    are out of reach)."""
    return _holding(ClosedLoop(priority=False))


def _holding(loop: ClosedLoop) -> ClosedLoop:
    loop.run(0.2)
    assert loop.request(AssistMode.DEPTH_HOLD) is ModeChange.ACCEPTED
    loop.run(4.0)
    loop.step_start = (loop.sim.time_s, loop.trace.depth_m[-1])  # type: ignore[attr-defined]
    assert loop.assist.set_depth_target(TARGET_M, loop.estimate.snapshot(loop.sim.time_s))
    loop.run(8.0)
    return loop


def test_engaged_depth_hold_holds_the_depth_of_engagement() -> None:
    loop = ClosedLoop()
    loop.run(0.2)
    start = loop.trace.depth_m[-1]
    loop.request(AssistMode.DEPTH_HOLD)
    span = loop.run(6.0)
    depth = loop.trace.array("depth_m")[span]
    assert np.abs(depth - start).max() <= 0.03  # 4.9 N of buoyancy integrated away (2.2 cm)
    free = ClosedLoop()
    free.run(6.2)
    assert start - free.trace.depth_m[-1] > 0.3  # without the hold it floats up


def test_half_metre_step_settles_in_5_s_overshoot_10_cm_steady_error_2_cm(
        holding: ClosedLoop) -> None:
    t0, start = holding.step_start  # type: ignore[attr-defined]
    tr = holding.trace
    m = step_metrics(tr.array("time_s"), tr.array("depth_m"), start, TARGET_M, t0, band_m=0.02)
    assert m.settle_s <= 5.0
    assert m.overshoot_m <= 0.10
    assert m.steady_error_m <= 0.02
    assert holding.trace.outputs[-1].depth_target_m == TARGET_M


def test_holds_4_cm_flying_full_forward(holding: ClosedLoop) -> None:
    span = holding.run(10.0, x=1000)
    depth = holding.trace.array("depth_m")[span]
    assert np.abs(depth - TARGET_M).max() <= 0.04  # 3.1 cm measured
    speed = holding.sim.nu[0]
    assert speed > 0.5  # it did fly forward


def test_rejects_a_20_n_vertical_disturbance_within_5_s(holding: ClosedLoop) -> None:
    holding.sim.set_external_force_ned(0.0, 0.0, 20.0)  # a tether pulling down
    t0 = holding.sim.time_s
    span = holding.run(6.0)
    time_s = holding.trace.array("time_s")[span] - t0
    error = np.abs(holding.trace.array("depth_m")[span] - TARGET_M)
    assert error.max() > 0.02  # the tug did move it
    assert error[time_s >= 5.0].max() <= 0.02


def test_full_forward_and_full_yaw_hold_depth_within_5_cm(holding: ClosedLoop) -> None:
    span = holding.run(10.0, x=1000, r=1000)
    depth = holding.trace.array("depth_m")[span]
    assert np.abs(depth - TARGET_M).max() <= 0.05
    turned = np.unwrap(holding.trace.array("yaw_rad")[span])
    assert abs(turned[-1] - turned[0]) > 5.0  # it turned, over a radian per second


def test_saturated_horizontal_subsystem_leaves_depth_its_authority(holding: ClosedLoop) -> None:
    span = holding.run(10.0, x=1000, y=1000, r=1000)  # beyond the horizontal attainable set
    depth = holding.trace.array("depth_m")[span]
    # 10.5 cm measured at full gain (the vehicle pitches up; docs/assist.md §4), 5 cm before the
    # loops were given their margins; without the priority the verticals would be scaled away
    assert np.abs(depth - TARGET_M).max() <= 0.12
    scales = np.array([a.subsystem_scales for a in holding.trace.allocations[span]])
    # beyond the horizontal attainable set nearly throughout (the yaw loop's N varies the scale)
    assert np.mean(scales[:, 0] < 0.95) > 0.9
    # The vertical subsystem kept its authority: the depth loop's Z (the priority, the pilot's
    # Z replaced) produced in full while the pilot's part is scaled under the common scale.
    allocs = holding.trace.allocations[span]
    z_asked = np.array([a.tau_demanded[2] for a in allocs])
    z_made = np.array([a.tau_achieved[2] for a in allocs])
    assert np.abs(z_asked).max() > 1.0
    np.testing.assert_allclose(z_made, z_asked, rtol=1e-6, atol=1e-6)


def integrator_growth_while_blocked(loop: ClosedLoop, span: slice) -> tuple[int, float]:
    """Cycles where a DOF was saturated (the allocation of the cycle before could not deliver
    it), and the largest growth of its integrator into that direction over one such cycle
    (depth ↔ Z, roll ↔ K, pitch ↔ M, yaw ↔ N). The saturation is read from the allocations
    themselves, so it holds also when the controller is not told about it."""
    tr = loop.trace
    owners = subsystem_of_dof(loop.config.vehicle)
    blocked_cycles, worst = 0, 0.0
    for k in range(span.start, span.stop):
        before, after = tr.outputs[k - 1], tr.outputs[k]
        feedback = SaturationFeedback.from_allocation(tr.allocations[k - 1])
        blocked = blocked_directions(feedback, owners)
        for axis, dof in enumerate((2, 3, 4, 5)):
            direction = blocked[dof]
            if direction and after.mode is not AssistMode.MANUAL:
                blocked_cycles += 1
                worst = max(worst, direction * (after.integrators[axis] - before.integrators[axis]))
    return blocked_cycles, worst


def test_no_integrator_grows_while_its_dof_is_saturated(holding_shared: ClosedLoop) -> None:
    holding = holding_shared
    span = holding.run(8.0, x=1000, y=1000)  # horizontal saturated: yaw N blocked
    blocked, growth = integrator_growth_while_blocked(holding, span)
    assert blocked > 100 and growth <= 1e-12
    # 100 N down is more than the verticals can lift (2 × 39.9 N): Z blocked upwards.
    holding.sim.set_external_force_ned(0.0, 0.0, 100.0)
    span = holding.run(4.0)
    blocked, growth = integrator_growth_while_blocked(holding, span)
    assert blocked > 100 and growth <= 1e-12
    assert holding.trace.depth_m[-1] > TARGET_M + 0.3  # it sank: the limit was real
    # Released, it comes back without a windup overshoot.
    holding.sim.set_external_force_ned(0.0, 0.0, 0.0)
    span = holding.run(8.0)
    depth = holding.trace.array("depth_m")[span]
    assert TARGET_M - depth.min() <= 0.07  # 5.4 cm measured: the P term, not a wound-up I
    assert abs(depth[-1] - TARGET_M) <= 0.02


def test_without_the_feedback_the_integrators_do_grow_while_saturated(
        holding_shared: ClosedLoop) -> None:
    holding = holding_shared
    # The contrast that gives the test above its meaning: blind to the allocation, the same
    # manoeuvre winds the heading integrator up while the allocator scales yaw away.
    start = len(holding.trace.outputs)
    for _ in range(400):
        holding.cycle(x=1000, y=1000)
        holding.feedback = NO_SATURATION
    blocked, growth = integrator_growth_while_blocked(holding, slice(start + 1, start + 400))
    assert blocked > 100 and growth > 1e-4
