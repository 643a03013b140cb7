"""The per-call path of one allocator, generated as a single straight-line Python function.

One ``allocate()`` on the standard BlueROV2 is a few hundred float operations; executed as calls
and loops over small tuples, Python's own overhead costs several times the arithmetic. So the
allocator's configuration (subsystems, modes, direction policy, bounds, coupling, PWM tables) is
turned once into the source of one function: the list fast path of the wrench check, each small
subsystem's kernel inlined (``allocator.kernels.emit_subsystem``), other subsystems called, the
coupling offsets and the shared scale in the order of ``allocator.sequence.solve_sequence``, the
final check and the PWM lookups, ending in ``Allocation.from_plain``. It computes exactly what
``solve_sequence`` computes (``Allocator.allocate_reference``); the batch path
(``allocator.batch``) is the independent check.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from allocator.allocation import Allocation, OutputPlan
from allocator.codegen import compile_function, lit
from allocator.feasibility import garus_ray, garus_sigma
from allocator.kernels import emit_subsystem
from allocator.modes import DirectionPolicy
from allocator.pwm_table import PwmTable
from allocator.sequence import Coupling
from allocator.subsystem import SubsystemSolver
from allocator.thruster_curve import ZERO_THRUST_N

__all__ = ["FastPathSpec", "build_allocate"]


@dataclass(frozen=True, eq=False)
class FastPathSpec:
    """What the generated function needs from the allocator."""

    solvers: Sequence[SubsystemSolver]
    dofs: Sequence[Sequence[int]]
    members: Sequence[Sequence[int]]
    couplings: Sequence[Coupling | None]
    n_thrusters: int
    pwm: PwmTable
    out: OutputPlan
    flush_to_zero: float
    # parse(tau_d) -> list[float]: the full check (raises AllocatorError), flushes tiny values.
    parse: Callable[[object], list[float]]
    # guarded(tau, f, tau_f, scales, accepted) -> Allocation: the scale-back for a non-finite f.
    guarded: Callable[..., Allocation]
    policy: DirectionPolicy = DirectionPolicy.PER_SUBSYSTEM


def _emit_parse(w: Callable[[str], None]) -> None:
    # Lists and float64 vectors of six are checked inline; anything else, or anything that fails
    # the cheap checks, goes through the full parse (which raises or flushes tiny values).
    w("    kind = type(tau_d)")
    w("    if kind is list and len(tau_d) == 6:")
    w("        try:")
    w("            tau = list(map(float, tau_d))")
    w("        except (TypeError, ValueError):")
    w("            tau = parse(tau_d)")
    w("    elif kind is ndarray and tau_d.dtype is F64 and tau_d.shape == (6,):")
    w("        tau = tau_d.tolist()")
    w("    else:")
    w("        tau = parse(tau_d)")
    w("    if not isfinite(sum(tau)) or min(map(abs, tau)) < FLUSH:")
    w("        tau = parse(tau)")


def _emit_pwm(w: Callable[[str], None], j: int, clamp: bool, neutral: int) -> None:
    zero = lit(ZERO_THRUST_N)

    def value(expr: str) -> str:
        return f"round(lo_ if (p := {expr}) < lo_ else hi_ if p > hi_ else p)" if clamp \
            else f"round({expr})"

    w(f"    if f{j} > {zero}:")
    w(f"        k, s, c = PG{j}[right(PS{j}, f{j}) - 1]")
    w(f"        q{j} = {value(f'k * (f{j} - s) + c')}")
    w(f"    elif f{j} < -{zero}:")
    w(f"        y = -f{j}")
    w(f"        k, s, c = NG{j}[right(NS{j}, y) - 1]")
    w(f"        q{j} = {value('k * (y - s) + c')}")
    w("    else:")
    w(f"        q{j} = {neutral}")


def _emit_solve(w: Callable[[str], None], ns: dict[str, object], k: int,
                solver: SubsystemSolver, demand: list[str], f_out: list[str],
                tf_out: list[str], depth: int, *, cap: str | None = None,
                fixed: list[str] | None = None) -> None:
    """One subsystem: its kernel inlined, or its solver called (larger subsystems)."""
    pad = "    " * depth
    if solver.plan is not None:
        for line in emit_subsystem(solver.plan, demand, f_out, tf_out, str(k), depth,
                                   cap=cap, fixed=fixed):
            w(line)
        return
    ns[f"K{k}"] = solver.kernel
    targets = f"({', '.join(f_out)},)" if f_out else "_"
    args = f"({', '.join(demand)},)"
    args += f", ({', '.join(fixed)},)" if fixed is not None else ""
    args += f", None, {cap}" if cap is not None else ""
    w(f"{pad}{targets}, ({', '.join(tf_out)},), s1_{k}, ok_{k}, sc_{k}, bb_{k} = K{k}({args})")


def _emit_offsets(w: Callable[[str], None], k: int, coupling: Coupling, depth: int) -> list[str]:
    """o<k>_<pos> = what the earlier thrusters produce on the subsystem's DOF number pos."""
    pad = "    " * depth
    names = []
    for pos, terms in enumerate(coupling):
        expr = " + ".join(["0.0", *(f"{lit(coef)} * f{j}" for j, coef in terms)])
        w(f"{pad}o{k}_{pos} = {expr}")
        names.append(f"o{k}_{pos}")
    return names


def _emit_per_subsystem(w: Callable[[str], None], ns: dict[str, object],
                        spec: FastPathSpec) -> list[str]:
    """Each subsystem on its own scale; the coupling cancelled first, as a fixed part."""
    scales = []
    for k, (solver, dofs, members, coupling) in enumerate(
            zip(spec.solvers, spec.dofs, spec.members, spec.couplings, strict=True)):
        demand = [f"tau[{i}]" for i in dofs]
        f_out = [f"f{j}" for j in members]
        tf_out = [f"tf{i}" for i in dofs]
        if coupling is None:
            _emit_solve(w, ns, k, solver, demand, f_out, tf_out, 1)
        else:
            o = _emit_offsets(w, k, coupling, 1)
            _emit_solve(w, ns, k, solver, demand, f_out, tf_out, 1,
                        fixed=[f"-{name}" for name in o])
            for name, i in zip(o, dofs, strict=True):
                w(f"    tf{i} = tf{i} + {name}")
        scales.append(f"sc_{k}")
    return scales


def _emit_whole_wrench(w: Callable[[str], None], ns: dict[str, object],
                       spec: FastPathSpec) -> list[str]:
    """One scale ``sw`` for all subsystems (``solve_sequence``'s WHOLE_WRENCH branch)."""
    w("    sw = 1.0")
    w("    s1w = 1.0")
    done: list[int] = []
    for k, (solver, dofs, members, coupling) in enumerate(
            zip(spec.solvers, spec.dofs, spec.members, spec.couplings, strict=True)):
        f_out = [f"f{j}" for j in members]
        tf_out = [f"tf{i}" for i in dofs]
        depth = 1
        if k > 0:
            w("    if sw == 0.0:")
            for name in f_out:
                w(f"        {name} = 0.0")
            w(f"        ok_{k}, bb_{k}, s1w = False, False, 0.0")
            w("    else:")
            depth = 2
        pad = "    " * depth
        demand = [f"tau[{i}]" for i in dofs]
        if coupling is not None:
            o = _emit_offsets(w, k, coupling, depth)
            demand = [f"{d} - {name} / sw" for d, name in zip(demand, o, strict=True)]
        _emit_solve(w, ns, k, solver, demand, f_out, tf_out, depth,
                    cap=None if k == 0 else "sw")
        w(f"{pad}if s1_{k} < s1w:")
        w(f"{pad}    s1w = s1_{k}")
        w(f"{pad}if sc_{k} < sw:")
        if done:
            w(f"{pad}    r = sc_{k} / sw")
            for j in done:
                w(f"{pad}    f{j} = f{j} * r")
        w(f"{pad}    sw = sc_{k}")
        done.extend(members)
    for dofs in spec.dofs:
        for i in dofs:
            w(f"    tf{i} = s1w * tau[{i}]")
    return ["sw"] * len(spec.solvers)


def build_allocate(spec: FastPathSpec) -> Callable[[object], Allocation]:
    """Generate and compile ``allocate(tau_d) -> Allocation`` for one allocator."""
    n = spec.n_thrusters
    ns: dict[str, object] = {
        "inf": math.inf, "isfinite": math.isfinite, "garus_sigma": garus_sigma,
        "garus_ray": garus_ray,
        "right": bisect.bisect_right, "from_plain": Allocation.from_plain, "OUT": spec.out,
        "parse": spec.parse, "guarded": spec.guarded, "FLUSH": spec.flush_to_zero,
        "ndarray": np.ndarray, "F64": np.dtype(np.float64),
        "lo_": spec.pwm.pwm_min_us, "hi_": spec.pwm.pwm_max_us}
    lines = ["def allocate(tau_d):"]
    w = lines.append
    _emit_parse(w)
    if spec.policy is DirectionPolicy.WHOLE_WRENCH:
        scs = _emit_whole_wrench(w, ns, spec)
    else:
        scs = _emit_per_subsystem(w, ns, spec)
    produced = {j for members in spec.members for j in members}
    controlled = {i for dofs in spec.dofs for i in dofs}
    oks = [f"ok_{k}" for k in range(len(spec.solvers))]
    bbs = [f"bb_{k}" for k in range(len(spec.solvers))]
    for j in range(n):
        if j not in produced:
            w(f"    f{j} = 0.0")
    for i in range(6):
        if i not in controlled:
            w(f"    tf{i} = 0.0")
    f_list = f"[{', '.join(f'f{j}' for j in range(n))}]"
    tf_list = f"[{', '.join(f'tf{i}' for i in range(6))}]"
    scales = f"({', '.join(scs)},)" if scs else "()"
    accepted = " and ".join(oks) or "True"
    back = " or ".join(bbs) or "False"
    w(f"    f = {f_list}")
    # Every solver ends by clipping into its bounds, which only a NaN could pass (a bug: the
    # inputs are finite); a finite sum of bounded values rules that out cheaply.
    w(f"    if not isfinite({' + '.join(f'f{j}' for j in range(n)) or '0.0'}):")
    w(f"        return guarded(tau, f, {tf_list}, list({scales}), {accepted})")
    pwm = spec.pwm
    for j, (pos_branch, neg_branch) in enumerate(pwm.branches):
        ns[f"PS{j}"], ns[f"PG{j}"] = pos_branch
        ns[f"NS{j}"], ns[f"NG{j}"] = neg_branch
        if j in produced:
            _emit_pwm(w, j, pwm.clamps, pwm.neutral_us)
        else:
            w(f"    q{j} = {pwm.neutral_us}")
    w(f"    return from_plain(OUT, f, [{', '.join(f'q{j}' for j in range(n))}], tau, {tf_list}, "
      f"{scales}, {accepted}, {back})")
    fn = compile_function(lines, "allocate", ns, "allocator fast path")
    return fn  # type: ignore[return-value]
