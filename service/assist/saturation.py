"""What the allocator could not produce last cycle, per DOF, as a direction to stop integrating.

The allocator returns, with every allocation, the demand it was given (``tau_demanded``), what
stage 1 accepted (``tau_feasible``: on the attainable set, along the demand's direction) and the
final fraction of the demand each subsystem produces (``subsystem_scales``: stage 1's scale times
any scale-back of stage 2). For DOF i of subsystem k the unattained part is the larger in
magnitude of ``tau_d[i] − tau_f[i]`` and ``(1 − s_k)·tau_d[i]``; a DOF no subsystem controls (M on
the standard BlueROV2) has ``tau_f[i] = 0`` and so is unattained in full. Its sign is the blocked
direction: more demand that way would be scaled away again, so an integrator must not grow that
way (it may still shrink).

Plain floats in, plain ints out: the controller core sees no allocator object.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from allocator import Allocation, Vehicle
from service.assist.modes import AssistMode

__all__ = ["NO_SATURATION", "SaturationFeedback", "blocked_directions", "reverse_yaw_moment",
           "split_for_allocation", "subsystem_of_dof"]

# Unattained parts below this (N or N·m), or this fraction of the demand, are rounding.
_ABS_TOL = 1e-6
_REL_TOL = 1e-6
_Z, _N = 2, 5


@dataclass(frozen=True)
class SaturationFeedback:
    """The previous cycle's allocation as plain numbers (wrench order X Y Z K M N)."""

    tau_demanded: tuple[float, ...]
    tau_feasible: tuple[float, ...]
    subsystem_scales: tuple[float, ...] = ()
    horizontal: tuple[float, float] = (0.0, 0.0)  # body X, Y produced (N)
    #: the yaw moment planned for the thrusters run in reverse (N·m; service.assist.coupling)
    reverse_yaw_nm: float = 0.0

    @classmethod
    def from_allocation(cls, allocation: Allocation,
                        yaw_row: Sequence[float] = ()) -> SaturationFeedback:
        """The three fields of an :class:`allocator.Allocation`; ``yaw_row`` (B's N row, one
        entry per thruster) gives ``reverse_yaw_nm`` (empty: 0)."""
        achieved = allocation.tau_achieved
        return cls(tuple(float(x) for x in allocation.tau_demanded),
                   tuple(float(x) for x in allocation.tau_feasible),
                   tuple(float(s) for s in allocation.subsystem_scales),
                   (float(achieved[0]), float(achieved[1])),
                   reverse_yaw_moment(allocation, yaw_row))

    @classmethod
    def from_priority_allocation(cls, allocation: Allocation, pilot: Sequence[float],
                                 owners: Sequence[int | None],
                                 yaw_row: Sequence[float] = ()) -> SaturationFeedback:
        """An :meth:`allocator.Allocator.allocate_priority` result with the corrections as its
        priority: what the assists asked (the demand less the pilot's part) against what of it
        was produced (the achieved wrench less the fraction of the pilot's part produced). The
        pilot's part being scaled blocks nothing: it yields to the assists, which keep their
        authority until the priority itself is out of reach."""
        scales = allocation.subsystem_scales
        demanded = [float(t) - p for t, p in zip(allocation.tau_demanded, pilot, strict=True)]
        achieved = allocation.tau_achieved
        feasible = []
        for i, k in enumerate(owners):
            feasible.append(0.0 if k is None else float(achieved[i]) - scales[k] * pilot[i])
        return cls(tuple(demanded), tuple(feasible), (),
                   (float(achieved[0]), float(achieved[1])),
                   reverse_yaw_moment(allocation, yaw_row))


def reverse_yaw_moment(allocation: Allocation, yaw_row: Sequence[float]) -> float:
    """The yaw moment (N·m) the allocation plans for its thrusters run in reverse: the sum of
    ``yaw_row[i]·f_i`` over ``f_i < 0`` (0 for an empty ``yaw_row``)."""
    if not yaw_row:
        return 0.0
    return float(sum(n * f for n, f in zip(yaw_row, allocation.thrust_list(), strict=True)
                     if f < 0.0))


def split_for_allocation(mode: AssistMode, pilot: Sequence[float],
                         correction: Sequence[float]) -> tuple[list[float], list[float]]:
    """(pilot's part, priority) for :meth:`allocator.Allocator.allocate_priority`.

    The correction is the priority and the pilot's demand the part that is scaled, except on
    a DOF the mode takes over, where the correction cancels the pilot's own demand and puts the
    loop's in its place: yaw N in every assisted mode (the stick is a rate command to the
    heading loop) and Z in DEPTH HOLD. There the sum goes whole into the priority, so that
    scaling the pilot's part never leaves a cancellation without what it cancels.
    """
    part, prio = list(pilot), list(correction)
    if mode is not AssistMode.MANUAL:
        part[_N], prio[_N] = 0.0, pilot[_N] + correction[_N]
        if mode is AssistMode.DEPTH_HOLD:
            part[_Z], prio[_Z] = 0.0, pilot[_Z] + correction[_Z]
    return part, prio


#: Before the first allocation: nothing is saturated.
NO_SATURATION = SaturationFeedback((0.0,) * 6, (0.0,) * 6, ())


def subsystem_of_dof(vehicle: Vehicle) -> tuple[int | None, ...]:
    """For each of the six DOFs, the index of the subsystem controlling it (None: none does)."""
    owner: list[int | None] = [None] * 6
    for k, sub in enumerate(vehicle.subsystems):
        for i in sub.dofs:
            owner[i] = k
    return tuple(owner)


def blocked_directions(feedback: SaturationFeedback,
                       owners: Sequence[int | None]) -> tuple[int, ...]:
    """Per DOF: +1 (no more positive demand attainable), -1 (no more negative), or 0."""
    out = []
    scales = feedback.subsystem_scales
    for i in range(6):
        tau_d = feedback.tau_demanded[i]
        gap = tau_d - feedback.tau_feasible[i]
        k = owners[i]
        if k is not None and k < len(scales):
            scaled_gap = (1.0 - scales[k]) * tau_d
            if abs(scaled_gap) > abs(gap):
                gap = scaled_gap
        if not math.isfinite(gap) or abs(gap) <= max(_ABS_TOL, _REL_TOL * abs(tau_d)):
            out.append(0)
        else:
            out.append(1 if gap > 0.0 else -1)
    return tuple(out)
