"""The per-call path of one allocator, generated as a single straight-line Python function.

One ``allocate()`` on the standard BlueROV2 is a few hundred float operations; executed as calls
and loops over small tuples, Python's own overhead costs several times the arithmetic. So the
allocator's configuration (subsystems, modes, bounds, coupling, PWM tables) is turned once into
the source of one function: the list fast path of the wrench check, each small subsystem's
kernel inlined (``allocator.kernels.emit_subsystem``), other subsystems called, the coupling
offsets, the final check and the PWM lookups, ending in ``Allocation.from_plain``. It computes
exactly what the kernels compute; the batch path (``allocator.batch``) is the independent check.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from allocator.allocation import Allocation, OutputPlan
from allocator.batch import Coupling
from allocator.kernels import compile_function, emit_subsystem, garus_sigma, lit
from allocator.pwm_table import PwmTable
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


def build_allocate(spec: FastPathSpec) -> Callable[[object], Allocation]:
    """Generate and compile ``allocate(tau_d) -> Allocation`` for one allocator."""
    n = spec.n_thrusters
    ns: dict[str, object] = {
        "inf": math.inf, "isfinite": math.isfinite, "garus_sigma": garus_sigma,
        "right": bisect.bisect_right, "from_plain": Allocation.from_plain, "OUT": spec.out,
        "parse": spec.parse, "guarded": spec.guarded, "FLUSH": spec.flush_to_zero,
        "ndarray": np.ndarray, "F64": np.dtype(np.float64),
        "lo_": spec.pwm.pwm_min_us, "hi_": spec.pwm.pwm_max_us}
    lines = ["def allocate(tau_d):"]
    w = lines.append
    _emit_parse(w)
    produced: set[int] = set()
    controlled: set[int] = set()
    oks, bbs, scs = [], [], []
    for k, (solver, dofs, members, coupling) in enumerate(
            zip(spec.solvers, spec.dofs, spec.members, spec.couplings, strict=True)):
        demand = [f"tau[{i}]" for i in dofs]
        if coupling is not None:
            for pos, terms in enumerate(coupling):
                expr = " + ".join(["0.0", *(f"{lit(coef)} * f{j}" for j, coef in terms)])
                w(f"    o{k}_{pos} = {expr}")
                demand[pos] = f"tau[{dofs[pos]}] - o{k}_{pos}"
        f_out = [f"f{j}" for j in members]
        tf_out = [f"tf{i}" for i in dofs]
        if solver.plan is not None:
            lines.extend(emit_subsystem(solver.plan, demand, f_out, tf_out, str(k), 1))
        else:
            ns[f"K{k}"] = solver.kernel
            targets = f"({', '.join(f_out)},)" if f_out else "_"
            w(f"    {targets}, ({', '.join(tf_out)},), s1_{k}, ok_{k}, sc_{k}, bb_{k} = "
              f"K{k}(({', '.join(demand)},))")
        if coupling is not None:
            for pos, i in enumerate(dofs):
                w(f"    tf{i} = tf{i} + o{k}_{pos}")
        produced.update(members)
        controlled.update(dofs)
        oks.append(f"ok_{k}")
        bbs.append(f"bb_{k}")
        scs.append(f"sc_{k}")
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
    fn = compile_function(lines, "allocate", ns, "<allocator fast path>")
    return fn  # type: ignore[return-value]
