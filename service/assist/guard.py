"""The oscillation guard: a loop that limit-cycles gives the vehicle back to the pilot.

A held axis (depth, roll, pitch, yaw) whose loop oscillates on a plant it was not tuned for (a
heavier payload, a long tether, a slow link) shakes the vehicle and wears the thrusters; the
pilot is better off flying by hand. :class:`OscillationGuard` watches each axis's loop output
and hold error every cycle and reports the first axis that is oscillating; the controller then
drops to MANUAL and never re-engages by itself (a new mode request clears the trip).

An axis is oscillating when either holds (thresholds: :class:`GuardConfig`):

(a) **saturated reversals**: the correction changes sign again and again, each sign change
    ending a half-cycle in which it reached its bound (``saturation_fraction`` of the loop's
    ``out_max``) or the allocator blocked it that way, each less than 1/``reversal_rate_hz``
    after the one before, and such sign changes span ``saturated_for_s``: a bang-bang limit
    cycle. The pilot's stick on the axis crossing its band (a stick reversed, released or
    taken) breaks the run: those reversals are asked for;
(b) **held swing**: while the axis holds a steady reference (its stick centred, settled), the
    hold error swung ``hold_swings`` times in a row from one extreme to the other by more than
    the axis's peak-to-peak bound, all within the last ``window_s``, the last of them at least
    ``hold_sustain`` times the first (not dying out), and the correction changed sign as often
    in that window: an oscillation. A slow drift makes no swing; a single disturbance makes
    one big swing (out and back) and a ringing that decays.

In (a) a sign change counts once the correction has crossed from beyond
+``hysteresis_fraction``·out_max to beyond −``hysteresis_fraction``·out_max (or back), so sensor
noise around zero is no reversal. In (b) an extreme of the hold error is taken once the error
has come back from it by half the bound.

Counting half-cycles of significant size within a supervision time is the idea of
Hägglund's oscillation detection ("A control-loop performance monitor", Control Engineering
Practice 3(11), 1995); the thresholds here are ours, set on the project's simulator
(``docs/assist.md``, "Oscillation guard").

Time is the daemon's clock (the ``now_s`` given to :meth:`OscillationGuard.update`); a gap in the
updates longer than ``_GAP_S`` (the loops were not running) forgets what was seen before it.
Pure Python, no I/O.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

from service.assist.errors import AssistError

__all__ = ["GUARD_PARAMS", "AxisReading", "GuardAxis", "GuardConfig", "GuardCriterion",
           "GuardParam", "OscillationGuard"]

_GAP_S = 0.25  # no update this long: the loops were not running, the history is void


class GuardAxis(enum.Enum):
    """An axis the guard watches; ``label`` is its name in status texts."""

    DEPTH = "depth"
    ROLL = "roll"
    PITCH = "pitch"
    YAW = "yaw"

    @property
    def label(self) -> str:
        """"DEPTH", "ROLL", "PITCH", "YAW"."""
        return self.name


class GuardCriterion(enum.Enum):
    """Which criterion tripped."""

    SATURATED = "saturated_reversals"  # (a)
    HOLD_SWING = "hold_swing"  # (b)


@dataclass(frozen=True)
class GuardConfig:
    """Thresholds of the oscillation guard (see the module docstring for the criteria)."""

    enabled: bool = True
    # (a) the correction at its bound, reversing faster than this, for this long
    reversal_rate_hz: float = 2.0
    saturated_for_s: float = 1.0
    saturation_fraction: float = 0.95  # of the loop's out_max: saturated
    hysteresis_fraction: float = 0.1  # of out_max, either side of 0: a sign change
    # (b) in hold: this many swings of the hold error, each beyond the axis's bound, in the window
    window_s: float = 2.0
    hold_swings: int = 3
    hold_sustain: float = 0.5  # the last of those swings over the first: not a decaying ringing
    roll_p2p_rad: float = math.radians(6.0)
    pitch_p2p_rad: float = math.radians(6.0)
    yaw_p2p_rad: float = math.radians(8.0)
    depth_p2p_m: float = 0.25

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            spec = GUARD_PARAMS[f.name]
            if f.name == "enabled":
                if not isinstance(value, bool):
                    raise AssistError(f"guard enabled: must be a bool, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise AssistError(f"guard {f.name}: must be a number, got {value!r}")
            if spec.integer and value != math.floor(value):
                raise AssistError(f"guard {f.name}: must be a whole number, got {value!r}")
            if not (math.isfinite(value) and spec.min_value <= value <= spec.max_value):
                raise AssistError(f"guard {f.name}: must be within [{spec.min_value:g}, "
                                  f"{spec.max_value:g}], got {value!r}")
        if self.hysteresis_fraction >= self.saturation_fraction:
            raise AssistError("guard hysteresis_fraction: must be below saturation_fraction")

    def swing_bound(self, axis: GuardAxis) -> float:
        """Criterion (b)'s peak-to-peak bound of ``axis`` (rad, or m for depth)."""
        return {GuardAxis.DEPTH: self.depth_p2p_m, GuardAxis.ROLL: self.roll_p2p_rad,
                GuardAxis.PITCH: self.pitch_p2p_rad, GuardAxis.YAW: self.yaw_p2p_rad}[axis]

    def params(self) -> dict[str, float]:
        """The thresholds as MAVLink parameter values, keyed by their ids."""
        return {GUARD_PARAMS[f.name].param_id: float(getattr(self, f.name))
                for f in dataclasses.fields(self)}

    @classmethod
    def from_params(cls, values: Mapping[str, float], base: GuardConfig | None = None
                    ) -> GuardConfig:
        """``base`` (default: the defaults) with the parameters in ``values`` replaced.

        Raises :class:`AssistError` for an unknown parameter id or an invalid value.
        """
        by_param = {p.param_id: name for name, p in GUARD_PARAMS.items()}
        changes: dict[str, bool | int | float] = {}
        for param_id, value in values.items():
            name = by_param.get(param_id)
            if name is None:
                raise AssistError(f"guard parameter {param_id!r}: unknown")
            number = float(value)
            if name == "enabled":
                changes[name] = number != 0.0
            elif GUARD_PARAMS[name].integer and number == math.floor(number):
                changes[name] = int(number)
            else:
                changes[name] = number
        return dataclasses.replace(base or cls(), **changes)  # type: ignore[arg-type]


@dataclass(frozen=True)
class GuardParam:
    """How one :class:`GuardConfig` field is a MAVLink parameter: id (<= 16 characters), the
    accepted range (also the field's validation), a description ending in its unit, and for an
    enumeration its labels."""

    param_id: str
    min_value: float
    max_value: float
    description: str
    integer: bool = False
    choices: Mapping[int, str] | None = field(default=None, hash=False)


#: The guard's parameters, by :class:`GuardConfig` field: declared once, used by the config's
#: validation and by the parameter table (``service.params.assist_params``).
GUARD_PARAMS: dict[str, GuardParam] = {
    "enabled": GuardParam("AS_GUARD", 0, 1, "Pilot assist oscillation guard: 0 off, 1 on",
                          integer=True, choices={0: "off", 1: "on"}),
    "reversal_rate_hz": GuardParam("AS_GUARD_RATE", 0.5, 10.0, "Oscillation guard (a): sign "
                                   "changes per second of a saturated correction, Hz"),
    "saturated_for_s": GuardParam("AS_GUARD_SAT_T", 0.2, 5.0, "Oscillation guard (a): "
                                  "saturated reversals lasting this long trip, s"),
    "saturation_fraction": GuardParam("AS_GUARD_SATF", 0.5, 1.0, "Oscillation guard: part of "
                                      "a loop's output bound counted as saturated, fraction"),
    "hysteresis_fraction": GuardParam("AS_GUARD_HYST", 0.01, 0.5, "Oscillation guard: part of "
                                      "the output bound a sign change passes, fraction"),
    "window_s": GuardParam("AS_GUARD_WIN", 0.5, 10.0, "Oscillation guard (b): window of the "
                           "held swings, s"),
    "hold_swings": GuardParam("AS_GUARD_SWING", 2, 20, "Oscillation guard (b): swings beyond "
                              "the bound, in a row, that trip", integer=True),
    "hold_sustain": GuardParam("AS_GUARD_SUST", 0.1, 1.0, "Oscillation guard (b): last swing "
                               "over the first at least (not dying out), fraction"),
    "roll_p2p_rad": GuardParam("AS_GUARD_RLL", 0.01, 1.0, "Oscillation guard (b): held roll "
                               "swing bound, peak to peak, rad"),
    "pitch_p2p_rad": GuardParam("AS_GUARD_PIT", 0.01, 1.0, "Oscillation guard (b): held pitch "
                                "swing bound, peak to peak, rad"),
    "yaw_p2p_rad": GuardParam("AS_GUARD_YAW", 0.01, 1.5, "Oscillation guard (b): held heading "
                              "swing bound, peak to peak, rad"),
    "depth_p2p_m": GuardParam("AS_GUARD_DEP", 0.02, 2.0, "Oscillation guard (b): held depth "
                              "swing bound, peak to peak, m"),
}


@dataclass(frozen=True)
class AxisReading:
    """One axis in one cycle, as the guard needs it.

    ``correction``: the loop's output (N for depth: the vertical force; N·m otherwise);
    ``bound``: its ``out_max`` (> 0); ``blocked``: the allocator's blocked direction of the
    axis's DOF (+1, -1, 0: :mod:`service.assist.saturation`); ``hold_error``: the error to a
    steady reference (rad, m) while the axis holds one, None otherwise (stick in use, settling,
    a commanded target on its way); ``command``: the pilot's stick on the axis beyond its band
    (signed, 0 centred), so that reversals the pilot asks for are not taken for the loop's.
    """

    correction: float
    bound: float
    blocked: int = 0
    hold_error: float | None = None
    command: float = 0.0


class _Swings:
    """The swings of a held error from one extreme to the next (a zig-zag with hysteresis)."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        """Forget everything seen."""
        self.direction = 0  # +1 rising towards a maximum, -1 falling, 0 not known yet
        self.first = 0.0  # the first value, until the direction is known
        self.extreme = 0.0  # of the leg under way
        self.extreme_s = 0.0
        self.last: tuple[float, float] | None = None  # the last extreme taken: (t, value)
        self.swings: deque[tuple[float, float]] = deque()  # (start t, size) of each swing
        self.started = False

    def add(self, now_s: float, value: float, hysteresis: float) -> None:
        """One sample; an extreme is taken once the value has come back by ``hysteresis``."""
        if not self.started:
            self.started, self.first = True, value
            self.extreme, self.extreme_s = value, now_s
            return
        if self.direction == 0:
            if abs(value - self.first) >= hysteresis:
                self.direction = 1 if value > self.first else -1
                self.extreme, self.extreme_s = value, now_s
            return
        if (value - self.extreme) * self.direction > 0.0:
            self.extreme, self.extreme_s = value, now_s
        elif (self.extreme - value) * self.direction >= hysteresis:
            if self.last is not None:
                self.swings.append((self.last[0], abs(self.extreme - self.last[1])))
            self.last = (self.extreme_s, self.extreme)
            self.direction = -self.direction
            self.extreme, self.extreme_s = value, now_s

    def oscillating(self, now_s: float, cfg: GuardConfig, bound: float) -> bool:
        """The last ``hold_swings`` swings each beyond ``bound``, all begun within the window,
        the last at least ``hold_sustain`` times the first."""
        while self.swings and now_s - self.swings[0][0] > cfg.window_s:
            self.swings.popleft()
        if len(self.swings) < cfg.hold_swings:
            return False
        sizes = [size for _, size in list(self.swings)[-cfg.hold_swings:]]
        return min(sizes) > bound and sizes[-1] >= cfg.hold_sustain * sizes[0]


class _AxisWatch:
    """What one axis did recently: the correction's reversals and the held error's swings."""

    def __init__(self) -> None:
        self.swings = _Swings()
        self.clear()

    def clear(self) -> None:
        """Forget everything seen."""
        self.side = 0  # +1 / -1: beyond which hysteresis band the correction last was
        self.half_saturated = False  # the half-cycle under way reached its bound
        self.chain_start_s: float | None = None  # first of unbroken saturated reversals
        self.last_saturated_s = 0.0  # the latest of them
        self.command_sign = 0  # of the pilot's stick on the axis
        self.sign = 0  # the correction's sign (0: exactly zero so far), for (b)
        self.sign_changes: deque[float] = deque()  # (b): in the hold, within the window
        self.swings.clear()

    def observe(self, now_s: float, reading: AxisReading, cfg: GuardConfig,
                swing_bound: float) -> GuardCriterion | None:
        """One cycle of this axis; the criterion it trips, or None."""
        bound, u = reading.bound, reading.correction
        if not (bound > 0.0 and math.isfinite(u)):
            self.clear()  # a loop with no authority: nothing to see
            return None
        command_sign = 1 if reading.command > 0.0 else -1 if reading.command < 0.0 else 0
        if command_sign != self.command_sign:
            self.command_sign = command_sign
            self.chain_start_s = None  # the pilot moved the stick: the reversal is the pilot's
        if self._saturated_reversals(now_s, u, bound, reading.blocked, cfg):
            return GuardCriterion.SATURATED
        error = reading.hold_error
        if error is None or not math.isfinite(error):
            self.sign_changes.clear()  # (b) looks at the hold alone
            self.swings.clear()
            self.sign = 0
            return None
        sign = 1 if u > 0.0 else -1 if u < 0.0 else 0
        if sign and self.sign and sign != self.sign:
            self.sign_changes.append(now_s)
        self.sign = sign or self.sign
        while self.sign_changes and now_s - self.sign_changes[0] > cfg.window_s:
            self.sign_changes.popleft()
        self.swings.add(now_s, error, 0.5 * swing_bound)
        if (len(self.sign_changes) >= cfg.hold_swings
                and self.swings.oscillating(now_s, cfg, swing_bound)):
            return GuardCriterion.HOLD_SWING
        return None

    def _saturated_reversals(self, now_s: float, u: float, bound: float, blocked: int,
                             cfg: GuardConfig) -> bool:
        """Criterion (a) after this sample."""
        band = cfg.hysteresis_fraction * bound
        side = 1 if u >= band else -1 if u <= -band else 0
        if side and side != self.side:
            if self.side:  # a reversal: was the half-cycle it ends saturated?
                if not self.half_saturated:
                    self.chain_start_s = None
                else:
                    if self.chain_start_s is None:
                        self.chain_start_s = now_s
                    self.last_saturated_s = now_s
            self.side, self.half_saturated = side, False
        if self.side and (u * self.side >= cfg.saturation_fraction * bound
                          or blocked == self.side):
            self.half_saturated = True
        if self.chain_start_s is not None and (
                now_s - self.last_saturated_s >= 1.0 / cfg.reversal_rate_hz):
            self.chain_start_s = None  # too slow for a fast limit cycle
        # the saturated reversals themselves span the time: a run that ends is no limit cycle
        return self.chain_start_s is not None and (
            self.last_saturated_s - self.chain_start_s >= cfg.saturated_for_s)


class OscillationGuard:
    """Per-axis oscillation watch; :attr:`tripped` is the axis that tripped, until :meth:`reset`.

    Once tripped it reports nothing more (the controller is in MANUAL) until :meth:`reset`,
    which the controller calls on every accepted mode request. The trip counters are kept for
    the daemon's life.
    """

    def __init__(self, config: GuardConfig | None = None) -> None:
        self.config = config or GuardConfig()
        # One watch per axis, with its swing bound beside it: looked up per cycle, so a list
        # (an enum member's hash is a Python call; a dict of them cost ~10 µs a cycle).
        self._watches = [(axis, _AxisWatch(), self.config.swing_bound(axis)) for axis in GuardAxis]
        self._last_s: float | None = None
        self._tripped: GuardAxis | None = None
        self._trips = dict.fromkeys(GuardAxis, 0)
        self._last_trip: tuple[GuardAxis, GuardCriterion, float] | None = None

    @property
    def tripped(self) -> GuardAxis | None:
        """The axis whose oscillation dropped the assists to MANUAL, None if no trip is in force."""
        return self._tripped

    @property
    def trips(self) -> dict[GuardAxis, int]:
        """Trips per axis since start (a copy)."""
        return dict(self._trips)

    @property
    def last_trip(self) -> tuple[GuardAxis, GuardCriterion, float] | None:
        """The latest trip: axis, criterion, time (s, the clock given to :meth:`update`)."""
        return self._last_trip

    def configure(self, config: GuardConfig) -> None:
        """New thresholds from now on; disabling forgets what was seen."""
        self.config = config
        self._watches = [(axis, watch, config.swing_bound(axis))
                         for axis, watch, _ in self._watches]
        if not config.enabled:
            self._forget()

    def reset(self) -> None:
        """A new mode request: clear the trip in force and start watching afresh."""
        self._tripped = None
        self._forget()

    def update(self, now_s: float, readings: Mapping[GuardAxis, AxisReading]
               ) -> GuardAxis | None:
        """One cycle at ``now_s`` (s) with the axes whose loops ran (an absent axis is
        forgotten); the axis that trips now, or None."""
        cfg = self.config
        if not cfg.enabled or self._tripped is not None:
            return None
        if self._last_s is None or not 0.0 <= now_s - self._last_s <= _GAP_S:
            self._forget()
        self._last_s = now_s
        for axis, watch, swing_bound in self._watches:
            reading = readings.get(axis)
            if reading is None:
                watch.clear()
                continue
            criterion = watch.observe(now_s, reading, cfg, swing_bound)
            if criterion is not None:
                self._tripped = axis
                self._trips[axis] += 1
                self._last_trip = (axis, criterion, now_s)
                self._forget()
                return axis
        return None

    def _forget(self) -> None:
        for _, watch, _ in self._watches:
            watch.clear()
        self._last_s = None
