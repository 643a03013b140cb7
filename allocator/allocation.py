"""The result of one allocation (and of a batch): thrusts, PWM, what was and was not achieved."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import FrozenInstanceError, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["Allocation", "BatchAllocation", "OutputPlan"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

_FIELDS = ("thrust_n", "pwm_us", "command_norm", "tau_demanded", "tau_feasible", "tau_achieved",
           "tau_unallocated", "scale", "subsystem_scales", "feasible", "saturated_upper",
           "saturated_lower", "bounded_back")


def _frozen(values: Any, dtype: type = np.float64) -> Any:
    arr: npt.NDArray[Any] = np.array(values, dtype=dtype)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class OutputPlan:
    """What an allocator's results share: B (6 × n), PWM neutral and spans, saturation limits."""

    b: FloatArray
    pwm_neutral_us: int
    pwm_up_span_us: float
    pwm_down_span_us: float
    sat_hi_n: FloatArray
    sat_lo_n: FloatArray


class Allocation:
    """Thrusts for one demanded wrench and the bookkeeping a controller needs (anti-windup).

    Wrenches are [X, Y, Z, K, M, N] in N and N·m (Fossen body frame). ``tau_achieved`` is B·f
    over all six DOFs, so cross-coupling (e.g. roll from the horizontal thrusters) shows up in
    ``tau_unallocated = tau_demanded - tau_achieved``. ``scale`` is the final fraction of the demand
    produced along its own direction (min over subsystems): the stage-1 scale, times the guard's
    scale-back when stage 2 would have left the bounds (then ``bounded_back`` is set). With the
    whole-wrench direction policy every subsystem has that one scale.

    Immutable, with the fields of a frozen dataclass; the arrays are read-only and built on first
    access (the per-call path produces plain floats, and most callers read two or three fields).
    """

    __slots__ = ("_cache", "_d")

    # _d = (plan, thrust list, pwm list, tau_d list, tau_f list, scales, feasible, bounded_back)
    _d: tuple[OutputPlan | None, Sequence[float], Sequence[int], Sequence[float],
              Sequence[float], tuple[float, ...], bool, bool]
    _cache: dict[str, Any]

    def __init__(self, thrust_n: npt.ArrayLike, pwm_us: npt.ArrayLike, command_norm: npt.ArrayLike,
                 tau_demanded: npt.ArrayLike, tau_feasible: npt.ArrayLike,
                 tau_achieved: npt.ArrayLike, tau_unallocated: npt.ArrayLike, scale: float,
                 subsystem_scales: tuple[float, ...], feasible: bool,
                 saturated_upper: npt.ArrayLike, saturated_lower: npt.ArrayLike,
                 bounded_back: bool) -> None:
        """Every field given explicitly (the allocator itself uses :meth:`from_plain`)."""
        cache: dict[str, Any] = {
            "thrust_n": _frozen(thrust_n), "pwm_us": _frozen(pwm_us, np.int64),
            "command_norm": _frozen(command_norm), "tau_demanded": _frozen(tau_demanded),
            "tau_feasible": _frozen(tau_feasible), "tau_achieved": _frozen(tau_achieved),
            "tau_unallocated": _frozen(tau_unallocated),
            "saturated_upper": _frozen(saturated_upper, np.bool_),
            "saturated_lower": _frozen(saturated_lower, np.bool_), "scale": float(scale)}
        _set_d(self, (None, cache["thrust_n"].tolist(), cache["pwm_us"].tolist(),
                      cache["tau_demanded"].tolist(), cache["tau_feasible"].tolist(),
                      tuple(float(s) for s in subsystem_scales), bool(feasible),
                      bool(bounded_back)))
        _set_cache(self, cache)

    @classmethod
    def from_plain(cls, plan: OutputPlan, thrust_n: Sequence[float], pwm_us: Sequence[int],
                   tau_demanded: Sequence[float], tau_feasible: Sequence[float],
                   subsystem_scales: tuple[float, ...], feasible: bool,
                   bounded_back: bool) -> Allocation:
        """The allocator's path: plain floats; the sequences are owned by the result from now on."""
        self = _new(cls)
        _set_d(self, (plan, thrust_n, pwm_us, tau_demanded, tau_feasible, subsystem_scales,
                      feasible, bounded_back))
        _set_cache(self, {})
        return self

    def __setattr__(self, name: str, value: object) -> None:
        raise FrozenInstanceError(f"cannot assign to field {name!r}")

    def __delattr__(self, name: str) -> None:
        raise FrozenInstanceError(f"cannot delete field {name!r}")

    def __reduce__(self) -> tuple[type[Allocation], tuple[Any, ...]]:
        # pickle and copy rebuild through the public constructor (the frozen __setattr__ would
        # refuse the default slot-by-slot restore).
        return Allocation, tuple(getattr(self, k) for k in _FIELDS)

    def __repr__(self) -> str:
        return "Allocation(" + ", ".join(f"{k}={getattr(self, k)!r}" for k in _FIELDS) + ")"

    def _plan_or_fail(self) -> OutputPlan:
        plan = self._d[0]
        assert plan is not None  # without a plan every derived field is in the cache
        return plan

    def _floats(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """thrust_n, tau_demanded, tau_feasible: one array built, three read-only views."""
        _, f, _, tau_d, tau_f, *_ = self._d
        n = len(f)
        flat = _frozen([*f, *tau_d, *tau_f])
        views = (flat[:n], flat[n:n + 6], flat[n + 6:])
        cache = self._cache
        cache["thrust_n"], cache["tau_demanded"], cache["tau_feasible"] = views
        return views

    # -- the fields ------------------------------------------------------------------------
    @property
    def thrust_n(self) -> FloatArray:
        """(n,) N along each thruster's d_b, always inside [f_min, f_max]."""
        a = self._cache.get("thrust_n")
        return self._floats()[0] if a is None else a

    @property
    def pwm_us(self) -> IntArray:
        """(n,) int µs per thruster, reversed thrusters handled, clamped to the PWM range."""
        a = self._cache.get("pwm_us")
        if a is None:
            a = self._cache["pwm_us"] = _frozen(self._d[2], np.int64)
        return a  # type: ignore[no-any-return]

    def pwm_list(self) -> list[int]:
        """``pwm_us`` as a new list of ints, without building the array (output encoders)."""
        return list(self._d[2])

    def thrust_list(self) -> list[float]:
        """``thrust_n`` as a new list of floats, without building the array."""
        return [float(f) for f in self._d[1]]

    @property
    def command_norm(self) -> FloatArray:
        """(n,) (pwm - neutral) / span of that side, in [-1, 1]."""
        a = self._cache.get("command_norm")
        if a is None:
            plan = self._plan_or_fail()
            neutral, up, down = plan.pwm_neutral_us, plan.pwm_up_span_us, plan.pwm_down_span_us
            a = self._cache["command_norm"] = _frozen(
                [(p - neutral) / (up if p >= neutral else down) for p in self._d[2]])
        return a  # type: ignore[no-any-return]

    @property
    def tau_demanded(self) -> FloatArray:
        """(6,) the demand as taken (components below FLUSH_TO_ZERO read as 0)."""
        a = self._cache.get("tau_demanded")
        return self._floats()[1] if a is None else a

    @property
    def tau_feasible(self) -> FloatArray:
        """(6,) stage 1's output per subsystem (0 on DOFs no subsystem controls)."""
        a = self._cache.get("tau_feasible")
        return self._floats()[2] if a is None else a

    @property
    def tau_achieved(self) -> FloatArray:
        """(6,) B · thrust_n."""
        a = self._cache.get("tau_achieved")
        if a is None:
            a = self._plan_or_fail().b @ self.thrust_n
            a.setflags(write=False)
            self._cache["tau_achieved"] = a
        return a

    @property
    def tau_unallocated(self) -> FloatArray:
        """(6,) tau_demanded - tau_achieved."""
        a = self._cache.get("tau_unallocated")
        if a is None:
            a = self.tau_demanded - self.tau_achieved
            a.setflags(write=False)
            self._cache["tau_unallocated"] = a
        return a

    @property
    def scale(self) -> float:
        """Min over subsystems of the final scale, in [0, 1]."""
        s = self._cache.get("scale")
        return min(self._d[5], default=1.0) if s is None else float(s)

    @property
    def subsystem_scales(self) -> tuple[float, ...]:
        """Final scale per subsystem: what the thrusters give on its DOFs (with coupling
        compensation, the earlier subsystems' contribution included) = scale · demand."""
        return self._d[5]

    @property
    def feasible(self) -> bool:
        """Stage 1 accepted the demand unscaled (every subsystem)."""
        return self._d[6]

    @property
    def bounded_back(self) -> bool:
        """Stage 2's raw answer left the bounds and was scaled back along its direction."""
        return self._d[7]

    @property
    def saturated_upper(self) -> BoolArray:
        """(n,) thrust at its upper bound (within 1e-9 relative)."""
        a = self._cache.get("saturated_upper")
        if a is None:
            a = self.thrust_n >= self._plan_or_fail().sat_hi_n
            a.setflags(write=False)
            self._cache["saturated_upper"] = a
        return a

    @property
    def saturated_lower(self) -> BoolArray:
        """(n,) thrust at its lower bound (within 1e-9 relative)."""
        a = self._cache.get("saturated_lower")
        if a is None:
            a = self.thrust_n <= self._plan_or_fail().sat_lo_n
            a.setflags(write=False)
            self._cache["saturated_lower"] = a
        return a

    def to_json_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (lists, floats, bools)."""
        return {
            "thrust_n": list(self._d[1]),
            "pwm_us": list(self._d[2]),
            "command_norm": self.command_norm.tolist(),
            "tau_demanded": list(self._d[3]),
            "tau_feasible": list(self._d[4]),
            "tau_achieved": self.tau_achieved.tolist(),
            "tau_unallocated": self.tau_unallocated.tolist(),
            "scale": self.scale,
            "subsystem_scales": list(self._d[5]),
            "feasible": self._d[6],
            "bounded_back": self._d[7],
            "saturated": {
                "upper": self.saturated_upper.tolist(),
                "lower": self.saturated_lower.tolist(),
            },
        }


@dataclass(frozen=True, eq=False)
class BatchAllocation:
    """Results of :meth:`Allocator.allocate_batch` for N wrenches, one row per wrench.

    Row i holds what ``allocate(tau[i])`` gives (thrust, PWM, wrenches, scales, flags).
    """

    thrust_n: FloatArray  # (N, n)
    pwm_us: IntArray  # (N, n)
    tau_demanded: FloatArray  # (N, 6)
    tau_feasible: FloatArray  # (N, 6)
    tau_achieved: FloatArray  # (N, 6) = thrust_n @ B.T
    scale: FloatArray  # (N,)
    subsystem_scales: FloatArray  # (N, number of subsystems)
    feasible: BoolArray  # (N,)
    bounded_back: BoolArray  # (N,)

    def __len__(self) -> int:
        return int(self.thrust_n.shape[0])

    @property
    def tau_unallocated(self) -> FloatArray:
        """(N, 6) tau_demanded - tau_achieved."""
        return np.asarray(self.tau_demanded - self.tau_achieved)


# Construction bypasses the frozen __setattr__ through the slots' own descriptors (cheaper than
# object.__setattr__ on the per-call path).
_new = object.__new__
_set_d = Allocation.__dict__["_d"].__set__
_set_cache = Allocation.__dict__["_cache"].__set__
