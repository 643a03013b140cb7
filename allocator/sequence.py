"""The subsystems in sequence: cross-coupling and the direction policy (the reference path).

Subsystems are solved in the vehicle's order; ``coupling`` lists, per DOF of a later subsystem,
what the earlier subsystems' thrusters produce there (on the BlueROV2, the horizontals' roll K).

* ``PER_SUBSYSTEM`` (Garus 2010's decomposition): each subsystem scales its own demand. With
  coupling, what the earlier thrusters produce on a later subsystem's DOFs is cancelled first,
  as a fixed part, and only the pilot's demand is scaled on top of it (``fixed`` in
  :meth:`SubsystemSolver.solve`): a roll of zero stays zero when the verticals saturate, as long
  as the cancellation itself is attainable.
* ``WHOLE_WRENCH``: one scale s for all. Each subsystem is solved with its scale capped at the
  running s, on its demand per unit of scale (the coupling at scale s divided by s); when it
  can give less, every earlier thrust is scaled down to its scale, which scales their coupling
  with them, so the achieved wrench on every controlled DOF is s times the demand. The earlier
  subsystems' thrusts are then their own answer scaled, not the minimum norm of the smaller
  demand: that is what keeps the coupling exactly consistent. s is the largest common scale
  whenever the coupling depends only on the earlier subsystems' wrench (on the BlueROV2 the
  horizontals' roll row lies in the span of their X, Y, N rows), else a lower bound of it.

This module is the plain-Python statement of that order of operations; ``allocator.fast_path``
generates the same steps as one function (``allocator.batch`` runs rows through that).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

from allocator.modes import DirectionPolicy
from allocator.subsystem import SubsystemSolver

__all__ = ["Coupling", "SequenceAnswer", "coupling_offsets", "solve_sequence",
           "solve_sequence_priority"]

#: Whole-wrench passes of :func:`solve_sequence_priority`, and the scale agreement they settle to.
_PRIORITY_PASSES = 24
_PRIORITY_RTOL = 1e-6  # the bisection's stop, relative to s
_AGREE_RTOL = 1e-9  # a subsystem's scale this close to s gives all of s · pilot (rounding)

#: Per DOF of a later subsystem: (earlier thruster, its B entry on that DOF) terms, in order.
Coupling = tuple[tuple[tuple[int, float], ...], ...]


class SequenceAnswer(NamedTuple):
    """Thrusts of every thruster and the bookkeeping of the whole allocation."""

    thrust_n: list[float]
    tau_feasible: list[float]  # 6 DOFs
    scales: list[float]  # per subsystem: the achieved wrench on its DOFs / the demand there
    accepted: bool
    bounded_back: bool


def coupling_offsets(coupling: Coupling, f: Sequence[float]) -> list[float]:
    """What the earlier thrusters ``f`` produce on each DOF of the subsystem (summed in order)."""
    out = []
    for terms in coupling:
        acc = 0.0
        for j, coef in terms:
            acc = acc + coef * f[j]
        out.append(acc)
    return out


def solve_sequence(tau: Sequence[float], solvers: Sequence[SubsystemSolver],
                   dofs: Sequence[Sequence[int]], members: Sequence[Sequence[int]],
                   couplings: Sequence[Coupling | None], n_thrusters: int,
                   policy: DirectionPolicy) -> SequenceAnswer:
    """One finite, flushed demand [X, Y, Z, K, M, N] through every subsystem."""
    f = [0.0] * n_thrusters
    tau_f = [0.0] * 6
    accepted, back = True, False
    if policy is DirectionPolicy.PER_SUBSYSTEM:
        scales = []
        for solver, sub_dofs, sub_members, coupling in zip(solvers, dofs, members, couplings,
                                                           strict=True):
            t = [tau[i] for i in sub_dofs]
            if coupling is None:
                ans = solver.solve(t)
                tf = ans.tau_feasible
            else:
                o = coupling_offsets(coupling, f)
                ans = solver.solve(t, fixed=[-x for x in o])
                tf = [x + y for x, y in zip(ans.tau_feasible, o, strict=True)]
            for j, x in zip(sub_members, ans.thrust_n, strict=True):
                f[j] = x
            for i, x in zip(sub_dofs, tf, strict=True):
                tau_f[i] = x
            scales.append(ans.scale)
            accepted = accepted and ans.accepted
            back = back or ans.bounded_back
        return SequenceAnswer(f, tau_f, scales, accepted, back)
    s = s1_min = 1.0
    done: list[int] = []
    for k, (solver, sub_dofs, sub_members, coupling) in enumerate(
            zip(solvers, dofs, members, couplings, strict=True)):
        if s == 0.0:  # an earlier subsystem can give nothing: nor can the whole wrench
            accepted, s1_min = False, 0.0
            continue
        t = [tau[i] for i in sub_dofs]
        if coupling is not None:
            t = [x - y / s for x, y in zip(t, coupling_offsets(coupling, f), strict=True)]
        ans = solver.solve(t) if k == 0 else solver.solve(t, cap=s)
        for j, x in zip(sub_members, ans.thrust_n, strict=True):
            f[j] = x
        if ans.stage1_scale < s1_min:
            s1_min = ans.stage1_scale
        accepted = accepted and ans.accepted
        back = back or ans.bounded_back
        if ans.scale < s:
            r = ans.scale / s
            for j in done:
                f[j] = f[j] * r
            s = ans.scale
        done.extend(sub_members)
    for sub_dofs in dofs:
        for i in sub_dofs:
            tau_f[i] = s1_min * tau[i]
    return SequenceAnswer(f, tau_f, [s] * len(solvers), accepted, back)


def solve_sequence_priority(pilot: Sequence[float], priority: Sequence[float],
                            solvers: Sequence[SubsystemSolver], dofs: Sequence[Sequence[int]],
                            members: Sequence[Sequence[int]], couplings: Sequence[Coupling | None],
                            n_thrusters: int, policy: DirectionPolicy) -> SequenceAnswer:
    """``priority`` produced first on every subsystem, ``pilot`` scaled within what remains.

    Each subsystem takes its priority part (minus what the earlier thrusters produce there, as
    with the coupling alone) as the fixed part of :meth:`SubsystemSolver.solve`, so a saturating
    pilot demand never takes authority from the priority (the assists' corrections): T f =
    priority + s_k · pilot. ``PER_SUBSYSTEM``: one pass, s_k per subsystem. ``WHOLE_WRENCH``:
    one s for all, found by passes on the demand s · pilot (s the smallest scale so far) until
    every subsystem gives all of it; a later subsystem's coupling follows the earlier ones'
    smaller thrusts, so on the BlueROV2 the second pass agrees. ``scales`` are the pilot's.
    """
    s = 1.0
    ans = _priority_pass(pilot, priority, s, solvers, dofs, members, couplings, n_thrusters)
    if policy is DirectionPolicy.PER_SUBSYSTEM or _agreed(ans.scales, s):
        return ans
    # The largest s at which every subsystem gives all of s · pilot. A subsystem without
    # coupling gives all of s · pilot exactly up to its first-pass scale, so when the smallest
    # first-pass scale is such a subsystem's and every subsystem gives all of it, it is the
    # answer (the saturated horizontals of the BlueROV2: two passes). Otherwise bisection
    # between the largest s known to be given in full and the smallest known not to be.
    k = min(range(len(ans.scales)), key=ans.scales.__getitem__)
    s = ans.scales[k]
    ans = _priority_pass(pilot, priority, s, solvers, dofs, members, couplings, n_thrusters)
    if _agreed(ans.scales, s):
        if couplings[k] is None:
            return ans._replace(scales=[s] * len(ans.scales))
        lo, hi, best = s, 1.0, ans
    else:
        lo, hi, best = 0.0, s, None
    for _ in range(_PRIORITY_PASSES):
        if hi - lo <= _PRIORITY_RTOL * hi:
            break
        s = 0.5 * (lo + hi)
        ans = _priority_pass(pilot, priority, s, solvers, dofs, members, couplings,
                             n_thrusters)
        if _agreed(ans.scales, s):
            lo, best = s, ans
        else:
            hi = s
    if best is None:
        best = _priority_pass(pilot, priority, 0.0, solvers, dofs, members, couplings,
                              n_thrusters)
    return best._replace(scales=[lo] * len(best.scales))


def _agreed(scales: Sequence[float], s: float) -> bool:
    return min(scales, default=1.0) >= s * (1.0 - _AGREE_RTOL)


def _priority_pass(pilot: Sequence[float], priority: Sequence[float], s: float,
                   solvers: Sequence[SubsystemSolver], dofs: Sequence[Sequence[int]],
                   members: Sequence[Sequence[int]], couplings: Sequence[Coupling | None],
                   n_thrusters: int) -> SequenceAnswer:
    f = [0.0] * n_thrusters
    tau_f = [0.0] * 6
    scales: list[float] = []
    accepted, back = True, False
    for solver, sub_dofs, sub_members, coupling in zip(solvers, dofs, members, couplings,
                                                       strict=True):
        t = [s * pilot[i] for i in sub_dofs]
        o = [0.0] * len(sub_dofs) if coupling is None else coupling_offsets(coupling, f)
        ans = solver.solve(t, fixed=[priority[i] - x for i, x in zip(sub_dofs, o, strict=True)])
        for j, x in zip(sub_members, ans.thrust_n, strict=True):
            f[j] = x
        for i, x, y in zip(sub_dofs, ans.tau_feasible, o, strict=True):
            tau_f[i] = x + y
        scales.append(s * ans.scale)
        accepted = accepted and ans.accepted and s == 1.0
        back = back or ans.bounded_back
    return SequenceAnswer(f, tau_f, scales, accepted, back)
