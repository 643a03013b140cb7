"""Per-call solvers for small subsystems, generated once per subsystem and modes.

At this size (d <= 3 DOFs, a few thrusters) numpy's per-call overhead (about 1 µs per operation)
and even Python's own loop and call overhead cost far more than the arithmetic, so a subsystem's
stage 1, stage 2 and bounds guard are emitted as straight-line Python source with its constants
written in as literals (``repr`` of a float reads back the same float), the mode decided, the
facets unrolled in ± pairs (one dot product serves a facet and its opposite), zero coefficients
and unit weights dropped — and compiled with ``exec``, as ``dataclasses`` and ``namedtuple`` do.
``allocator.fast_path`` inlines the same lines into one whole-allocation function. Measured in
bench/allocator.py.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from allocator.codegen import Lines, compile_function, dot, emit_box_limit, lit
from allocator.feasibility import INSIDE_RTOL, garus_ray, garus_sigma
from allocator.modes import Distribution, Feasibility

__all__ = ["BOUNDED_BACK_RTOL", "NULL_TINY", "TOWARDS", "Kernel", "KernelAnswer", "SmallPlan",
           "emit_subsystem", "make_small_kernel"]

#: A guard scale-back smaller than this (relative) is rounding at a vertex, not a real overshoot.
BOUNDED_BACK_RTOL = 1e-9
#: A facet only limits a ray moving towards it; below this c·u (|u| <= 1) the ray runs along it
#: and rounding noise would otherwise divide h by ~0.
TOWARDS = 1e-14
#: Null-vector components at or below this are taken as 0 (the bound does not involve alpha).
NULL_TINY = 1e-15

# (thrust per member, stage-1 wrench on the subsystem's DOFs, stage-1 scale, accepted unscaled,
#  final scale along the demand, bounded back by the guard)
KernelAnswer = tuple[list[float], list[float], float, bool, float, bool]


class Kernel(Protocol):
    """kernel(demand, fixed part or None, cap or None) -> KernelAnswer."""

    def __call__(self, tau: Sequence[float], fixed: Sequence[float] | None = None,
                 cap: float | None = None, /) -> KernelAnswer: ...


Row3 = tuple[float, float, float]


@dataclass(frozen=True)
class SmallPlan:
    """Constants of one full-rank subsystem with d <= 3 and a null space of dimension <= 1.

    Matrices are padded to three columns with zeros. ``g_rows``/``null``/``lb_g``/``ub_g`` are in
    weight-scaled coordinates (bounds widened by BOX_RELAX); ``root_w`` is None when every weight
    is 1.
    """

    d: int
    n: int
    feasibility: Feasibility
    distribution: Distribution
    facet_pairs: tuple[tuple[float, float, float, float, float], ...]  # (c, h(c), h(-c))
    tau_max: Row3  # Garus' tau_i^max, padded with 1.0
    pinv_rows: tuple[Row3, ...]
    g_rows: tuple[Row3, ...]
    null: tuple[float, ...] | None
    root_w: tuple[float, ...] | None
    lb_g: tuple[float, ...]
    ub_g: tuple[float, ...]
    empty_gap: float
    lb: tuple[float, ...]
    ub: tuple[float, ...]


def emit_subsystem(p: SmallPlan, demand: Sequence[str], f_out: Sequence[str],
                   tf_out: Sequence[str], tag: str, depth: int, *, cap: str | None = None,
                   fixed: Sequence[str] | None = None) -> list[str]:
    """Source lines: the demand expressions → thrust, stage-1 wrench and flags.

    Binds the names in ``f_out`` (n), ``tf_out`` (d) and ``s1_<tag>``, ``ok_<tag>`` (accepted
    unscaled), ``sc_<tag>`` (final scale) and ``bb_<tag>`` (bounded back); other names it uses
    are scratch. ``inf``, ``garus_sigma`` and ``garus_ray`` must be in the function's globals.

    ``cap`` (an expression in [0, 1]): the scale may not exceed it (one scale shared by several
    subsystems). ``fixed`` (d expressions): a part produced first and whatever the demand, the
    demand scaled on top of it: T f = fixed + sc·demand (see :func:`_emit_fixed`).
    """
    w = Lines()
    w.depth = depth
    if fixed is not None:
        assert cap is None, "a fixed part and a cap are never combined"
        _emit_fixed(w, p, demand, fixed, f_out, tf_out, tag)
        return w.lines
    d, n = p.d, p.n
    t = [f"t{i}" for i in range(d)]
    u = [f"u{i}" for i in range(d)]
    x = [f"x{j}" for j in range(n)]
    for name, expr in zip(t, demand, strict=True):
        w(f"{name} = {expr}")
    w("m = max(" + ", ".join(f"abs({v})" for v in t) + ")" if d > 1 else f"m = abs({t[0]})")
    w("if m == 0.0:")
    w.depth += 1
    for name in (*f_out, *tf_out):
        w(f"{name} = 0.0")
    w(f"s1_{tag} = sc_{tag} = 1.0")
    w(f"ok_{tag} = True")
    w(f"bb_{tag} = False")
    w.depth -= 1
    w("else:")
    w.depth += 1
    # The unit-max direction: 1e300-sized demands neither overflow nor lose their direction.
    for ui, ti in zip(u, t, strict=True):
        w(f"{ui} = {ti} / m")
    if cap is None:
        w(f"ok_{tag} = True")
        w("c = m")
    else:
        w(f"ok_{tag} = {cap} >= 1.0")
        w(f"c = m * {cap}")
    if p.feasibility is Feasibility.EXACT:
        _emit_facet_limit(w, p, u)
        w("if limit < c:" if cap is not None else "if limit < m:")
        w(f"    c, ok_{tag} = (limit if limit > 0.0 else 0.0), False")
    elif p.feasibility is Feasibility.GARUS:
        if all(tm > 0.0 for tm in p.tau_max[:d]):
            w("sigma = " + " + ".join(f"abs({ui}) / {lit(tm)}" for ui, tm in zip(u, p.tau_max,
                                                                                 strict=False)))
        else:
            w(f"sigma = garus_sigma(({', '.join(u)},), ({', '.join(map(lit, p.tau_max[:d]))},))")
        w(f"if sigma * {'c' if cap is not None else 'm'} > 1.0:  "
          "# eq. (6) fails: eq. (8) without its division by tau_d1")
        w(f"    c, ok_{tag} = 1.0 / sigma, False")
    w(f"s1_{tag} = c / m")
    for name, ui in zip(tf_out, u, strict=True):
        w(f"{name} = {ui} * c")
    _emit_stage2(w, p, tf_out, f_out, u, x, tag)
    if cap is not None:  # (m · cap) / m can come back an ulp above the cap
        w(f"if s1_{tag} > {cap}:")
        w(f"    s1_{tag} = {cap}")
        w(f"if sc_{tag} > {cap}:")
        w(f"    sc_{tag} = {cap}")
    return w.lines


def _emit_facet_limit(w: Lines, p: SmallPlan, u: Sequence[str],
                      e: Sequence[str] | None = None) -> None:
    """``limit``: the largest c with c·u (``e`` + c·u with a fixed part) inside every facet
    pair's half-spaces; with a fixed part, ``out`` is set when ``e`` itself is outside."""
    w("limit = inf")
    for a0, a1, a2, h_plus, h_minus in p.facet_pairs:
        w(f"ct = {dot((a0, a1, a2), u)}")
        if e is not None:
            w(f"ce = {dot((a0, a1, a2), e)}")
        w(f"if ct > {lit(TOWARDS)}:")
        w(f"    r = {lit(h_plus) if e is None else f'({lit(h_plus)} - ce)'} / ct")
        w("    if r < limit:")
        w("        limit = r")
        if math.isfinite(h_minus):
            w(f"elif ct < {lit(-TOWARDS)}:")
            w(f"    r = {lit(h_minus) if e is None else f'({lit(h_minus)} + ce)'} / -ct")
            w("    if r < limit:")
            w("        limit = r")
        if e is not None:
            tol = INSIDE_RTOL * max(abs(h_plus), abs(h_minus) if math.isfinite(h_minus) else 0.0)
            w(f"if ce > {lit(h_plus + tol)}" + (f" or ce < {lit(-h_minus - tol)}:"
                                                 if math.isfinite(h_minus) else ":"))
            w("    out = True")


def _emit_min_norm_or(w: Lines, p: SmallPlan, tf: Sequence[str], x: Sequence[str], tag: str,
                      *, scaled: bool) -> None:
    """The bounded minimum-norm solution of ``tf`` scaled back into the box (``scaled``: also
    into y0, y1, ..), then ``else:`` opened for the pseudo-inverse path the caller writes
    (taken when ``mn`` is false: no bounded minimum-norm solution)."""
    _emit_min_norm(w, p, tf, x)
    w("if mn:")
    w.depth += 1
    emit_box_limit(w, x, list(zip(p.lb, p.ub, strict=True)), "lam", "1.0")
    w(f"sc_{tag} = s1_{tag} * lam")
    w(f"bb_{tag} = lam < {lit(1.0 - BOUNDED_BACK_RTOL)}")
    if scaled:
        for j, xj in enumerate(x):
            w(f"y{j} = {xj} * lam")
    w.depth -= 1
    w("else:")
    w.depth += 1


def _emit_stage2(w: Lines, p: SmallPlan, tf: Sequence[str], f_out: Sequence[str],
                 u: Sequence[str], x: Sequence[str], tag: str) -> None:
    """Stage 2 for ``tf`` = c·u, then the guard along u and the final clip into f_out."""
    bounds = list(zip(p.lb, p.ub, strict=True))
    if p.distribution is Distribution.MIN_NORM:
        _emit_min_norm_or(w, p, tf, x, tag, scaled=False)
    # Pseudo-inverse (chosen, or the fallback for an unattainable pass-through demand): along
    # the direction, then scaled back inside the box. Never clipped per thruster.
    for xj, row in zip(x, p.pinv_rows, strict=True):
        w(f"{xj} = {dot(row, u)}")
    emit_box_limit(w, x, bounds, "limit", "inf")
    w("lam = c if c < limit else limit")
    w(f"sc_{tag} = lam / m")
    w(f"bb_{tag} = limit < c * {lit(1.0 - BOUNDED_BACK_RTOL)}")
    if p.distribution is Distribution.MIN_NORM:
        w.depth -= 1
    # After the scaling only rounding is left to remove (an ulp or so past a bound).
    for name, xj, (lo, hi) in zip(f_out, x, bounds, strict=True):
        w(f"y = {xj} * lam")
        w(f"{name} = {lit(lo)} if y < {lit(lo)} else {lit(hi)} if y > {lit(hi)} else y")


def _emit_fixed(w: Lines, p: SmallPlan, demand: Sequence[str], fixed: Sequence[str],
                f_out: Sequence[str], tf_out: Sequence[str], tag: str) -> None:
    """The subsystem with a fixed part e: the largest c <= m with e + c·u attainable (stage 1
    from the point e instead of the origin), stage 2 on e + c·u, the guard along u from e.

    When e alone is outside the set (stage 1) or the box (the pseudo-inverse), the demand gets
    nothing and e is produced as far as it goes along its own direction (scale 0)."""
    d, n = p.d, p.n
    t = [f"t{i}" for i in range(d)]
    e = [f"e{i}" for i in range(d)]
    u = [f"u{i}" for i in range(d)]
    x = [f"x{j}" for j in range(n)]
    for name, expr in zip([*t, *e], [*demand, *fixed], strict=True):
        w(f"{name} = {expr}")
    w("m = max(" + ", ".join(f"abs({v})" for v in t) + ")" if d > 1 else f"m = abs({t[0]})")
    w("if m == 0.0:")
    for ui in u:
        w(f"    {ui} = 0.0")
    w("else:")
    for ui, ti in zip(u, t, strict=True):
        w(f"    {ui} = {ti} / m")
    w("out = False")
    w("c = m")
    if p.feasibility is Feasibility.EXACT:
        _emit_facet_limit(w, p, u, e)
        w("if out:")
        w("    c = 0.0")
        w("elif limit < m:")
        w("    c = limit if limit > 0.0 else 0.0")
    elif p.feasibility is Feasibility.GARUS:
        w(f"c, out = garus_ray(({', '.join(e)},), ({', '.join(u)},), "
          f"({', '.join(map(lit, p.tau_max[:d]))},), m)")
    w(f"ok_{tag} = not out and c == m")
    w(f"s1_{tag} = c / m if m > 0.0 else (0.0 if out else 1.0)")
    for name, ei, ui in zip(tf_out, e, u, strict=True):
        w(f"{name} = {ei} + {ui} * c")
    bounds = list(zip(p.lb, p.ub, strict=True))
    if p.distribution is Distribution.MIN_NORM:
        _emit_min_norm_or(w, p, tf_out, x, tag, scaled=True)
    # The pseudo-inverse from the fixed part: a = T+ e, then along T+ u while inside the box.
    a = [f"a{j}" for j in range(n)]
    w("inbox = True")
    for aj, xj, row, (lo, hi) in zip(a, x, p.pinv_rows, bounds, strict=True):
        w(f"{aj} = {dot(row, e)}")
        w(f"{xj} = {dot(row, u)}")
        w(f"if not {lit(lo)} <= {aj} <= {lit(hi)}:")
        w("    inbox = False")
    w("if inbox:")
    w.depth += 1
    w("limit = inf")
    for aj, xj, (lo, hi) in zip(a, x, bounds, strict=True):
        w(f"if {xj} > 0.0:")
        w(f"    r = ({lit(hi)} - {aj}) / {xj}")
        w("    if r < limit:")
        w("        limit = r")
        w(f"elif {xj} < 0.0:")
        w(f"    r = ({lit(lo)} - {aj}) / {xj}")
        w("    if r < limit:")
        w("        limit = r")
    w("if limit < 0.0:")
    w("    limit = 0.0")
    w("lam = c if c < limit else limit")
    w(f"sc_{tag} = lam / m if m > 0.0 else 1.0")
    w(f"bb_{tag} = limit < c * {lit(1.0 - BOUNDED_BACK_RTOL)}")
    for j, (aj, xj) in enumerate(zip(a, x, strict=True)):
        w(f"y{j} = {aj} + {xj} * lam")
    w.depth -= 1
    w("else:")
    w.depth += 1
    emit_box_limit(w, a, bounds, "lam", "inf")
    w("if lam > 1.0:")
    w("    lam = 1.0")
    w(f"sc_{tag} = 0.0")
    w(f"bb_{tag} = True")
    w(f"ok_{tag} = False")
    for j, aj in enumerate(a):
        w(f"y{j} = {aj} * lam")
    w.depth -= 1
    if p.distribution is Distribution.MIN_NORM:
        w.depth -= 1
    for j, (name, (lo, hi)) in enumerate(zip(f_out, bounds, strict=True)):
        w(f"{name} = {lit(lo)} if y{j} < {lit(lo)} else {lit(hi)} if y{j} > {lit(hi)} else y{j}")


def _emit_min_norm(w: Lines, p: SmallPlan, tf: Sequence[str], x: Sequence[str]) -> None:
    """Bounded minimum norm into x (when ``mn`` is true): the interval on the null-space
    coefficient alpha (f = g0 + alpha·n, g0 ⟂ n, so the minimum is alpha = 0 clipped into the
    intersection of the bounds' intervals), or the box check when there is no null space."""
    g = [f"g{j}" for j in range(p.n)]
    for gj, row in zip(g, p.g_rows, strict=True):
        w(f"{gj} = {dot(row, tf)}")
    box = list(zip(p.lb_g, p.ub_g, strict=True))
    if p.null is None:
        w("mn = " + " and ".join(f"{lit(lo)} <= {gj} <= {lit(hi)}"
                                 for gj, (lo, hi) in zip(g, box, strict=True)))
        xs = g
    else:
        w("mn = True")
        w("lo = -inf")
        w("hi = inf")
        for gj, v, (low, up) in zip(g, p.null, box, strict=True):
            if -NULL_TINY <= v <= NULL_TINY:
                w(f"if not {lit(low)} <= {gj} <= {lit(up)}:")
                w("    mn = False")
                continue
            first, second = (up, low) if v < 0.0 else (low, up)
            w(f"a = ({lit(first)} - {gj}) / {lit(v)}")
            w("if a > lo:")
            w("    lo = a")
            w(f"b = ({lit(second)} - {gj}) / {lit(v)}")
            w("if b < hi:")
            w("    hi = b")
        w("if mn:")
        w("    if lo > hi:")
        w(f"        mn = lo - hi <= {lit(p.empty_gap)}")
        w("        alpha = 0.5 * (lo + hi)")
        w("    else:")
        w("        alpha = 0.0 if lo <= 0.0 <= hi else (lo if lo > 0.0 else hi)")
        xs = [f"({gj} + alpha * {lit(v)})" for gj, v in zip(g, p.null, strict=True)]
    w("if mn:")
    roots = p.root_w or (1.0,) * p.n
    for xj, expr, r in zip(x, xs, roots, strict=True):
        w(f"    {xj} = {expr}" + ("" if r == 1.0 else f" / {lit(r)}"))


def make_small_kernel(p: SmallPlan, *, fixed: bool = False, cap: bool = False) -> Kernel:
    """The per-call solver for ``p``: (demand, fixed part or None, cap or None) →
    :data:`KernelAnswer`; ``fixed`` / ``cap`` choose the variant (see :func:`emit_subsystem`)."""
    f = [f"f{j}" for j in range(p.n)]
    tf = [f"tf{i}" for i in range(p.d)]
    lines = ["def kernel(tau, fixed=None, cap=None):",
             f"    {', '.join(f'd{i}' for i in range(p.d))}, = tau"]
    if fixed:
        lines.append(f"    {', '.join(f'k{i}' for i in range(p.d))}, = fixed")
    lines += emit_subsystem(p, [f"d{i}" for i in range(p.d)], f, tf, "k", 1,
                            cap="cap" if cap else None,
                            fixed=[f"k{i}" for i in range(p.d)] if fixed else None)
    lines.append(f"    return [{', '.join(f)}], [{', '.join(tf)}], s1_k, ok_k, sc_k, bb_k")
    fn = compile_function(lines, "kernel", {"inf": math.inf, "garus_sigma": garus_sigma,
                                            "garus_ray": garus_ray},
                          "allocator subsystem kernel")
    return fn  # type: ignore[return-value]
