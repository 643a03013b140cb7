"""Tunable parameters: specs, validation, atomic persistence and change observers.

The registry is generic; the daemon declares the actual parameters. Every way of tuning the
vehicle (MAVLink ``PARAM_SET``, MQTT ``tuning/set``) goes through :meth:`ParameterRegistry.set`,
so one set of rules decides what is accepted, and every observer sees every accepted change.

Values are floats because MAVLink parameters are REAL32 on this component (see
docs/interfaces.md); ids are at most 16 characters, the length of ``PARAM_VALUE.param_id``.

Persistence file (JSON): one flat object holding only the values that differ from their
defaults, keys sorted, integer parameters written as JSON integers::

    {"PILOT_GAIN": 0.8, "FEAS_MODE": 2}

It is rewritten after every accepted change, atomically and durably
(`service.atomic_file.write_atomic`): after a crash the file is the old or the new version.
By default `set`/`set_many` write it before they return. In the daemon,
:meth:`ParameterRegistry.persist_in_background` moves the writes to a thread, coalesced: a
change applies at once, each one gets a generation number, and `wait_saved` /
`subscribe_saved` say when the file holds it, so an answer can still wait for the disk.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import numbers
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from service.atomic_file import remove_stale_temps, write_atomic
from service.errors import ConfigError
from service.params.effect import Effect
from service.params.file import BackgroundSaver, read_param_file

__all__ = [
    "PARAM_ID_MAX_LEN",
    "ParamSpec",
    "ParameterRegistry",
    "SetResult",
    "Subscriber",
    "Validator",
]

_log = logging.getLogger(__name__)

PARAM_ID_MAX_LEN = 16
"""Length of MAVLink's ``param_id`` field (PARAM_VALUE / PARAM_SET)."""

# A GCS echoes a value back as float32, so a bound such as 0.1 comes back as 0.10000000149.
# Values within float32 rounding of a bound are taken as the bound instead of refused.
_FLOAT32_REL_EPS = 2.0**-23

Subscriber = Callable[[str, float], None]
"""Observer called as ``callback(name, new_value)`` after each accepted change."""

Validator = Callable[[str, float, Mapping[str, float]], str | None]
"""Daemon hook ``validator(name, value, proposed)`` -> refusal reason or None.

``proposed`` is the full parameter set with the candidate value applied (read-only), so the
hook can check combinations (e.g. a lower bound below an upper bound).
"""


@dataclass(frozen=True)
class ParamSpec:
    """One tunable parameter.

    ``name``: at most 16 printable ASCII characters without spaces, not starting with ``_``
    (reserved for request metadata on MQTT). ``default`` lies in ``[min_value, max_value]``.
    ``integer``: only whole numbers are accepted. ``choices``: an enumeration, value -> label;
    implies ``integer`` and restricts the accepted values to its keys. ``effect``: what a change
    touches in the daemon (`service.params.effect.Effect`), declared with the parameter; None
    for a registry nothing acts on (the daemon's parameters all declare one).
    """

    name: str
    default: float
    min_value: float
    max_value: float
    description: str
    integer: bool = False
    choices: Mapping[int, str] | None = field(default=None, hash=False)
    effect: Effect | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        name = self.name
        if not name or len(name) > PARAM_ID_MAX_LEN:
            raise ValueError(f"parameter name must have 1..16 characters, got {name!r}")
        if not all(33 <= ord(c) <= 126 for c in name) or name.startswith("_"):
            raise ValueError(f"parameter name must be printable ASCII, no '_' first: {name!r}")
        for label in ("default", "min_value", "max_value"):
            value = getattr(self, label)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f"{name}: {label} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"{name}: {label} must be finite, got {value!r}")
            object.__setattr__(self, label, float(value))
        if self.choices is not None:
            if not self.choices or not all(
                isinstance(k, int) and not isinstance(k, bool) for k in self.choices
            ):
                raise ValueError(f"{name}: choices must map integers to labels")
            object.__setattr__(self, "choices", MappingProxyType(dict(self.choices)))
            object.__setattr__(self, "integer", True)
        if self.min_value > self.max_value:
            raise ValueError(f"{name}: min_value {self.min_value} > max_value {self.max_value}")
        reason = self.check(self.default)
        if reason is not None:
            raise ValueError(f"{name}: default {self.default}: {reason}")

    def check(self, value: float) -> str | None:
        """Why the finite ``value`` is not acceptable for this spec, or None when it is."""
        if self.integer and value != math.floor(value):
            return "must be a whole number"
        if not self.min_value <= value <= self.max_value:
            return f"out of range [{_fmt(self.min_value)}, {_fmt(self.max_value)}]"
        if self.choices is not None and int(value) not in self.choices:
            allowed = ", ".join(f"{k}={v}" for k, v in sorted(self.choices.items()))
            return f"not one of {allowed}"
        return None

    def snap(self, value: float) -> float:
        """``value`` moved onto a bound when it is off by float32 rounding only."""
        for bound in (self.min_value, self.max_value):
            if abs(value - bound) <= _FLOAT32_REL_EPS * max(1.0, abs(bound)):
                return bound
        return value


@dataclass(frozen=True)
class SetResult:
    """Outcome of one set request. ``value`` is the parameter's value after the request
    (unchanged when refused; NaN for an unknown name); ``reason`` says why it was refused."""

    name: str
    ok: bool
    value: float
    reason: str | None = None


class ParameterRegistry:
    """The daemon's tunable parameters, validated, persisted and observable.

    Use from one thread (the daemon's event loop). ``set`` and ``set_many`` never raise for bad
    input; they write the persistence file synchronously (one fsync per call), so a change
    they report as accepted survives a crash, unless :meth:`persist_in_background` moved the
    writes to a thread (then :meth:`wait_saved` says when a change is on disk).
    """

    def __init__(
        self,
        specs: Iterable[ParamSpec],
        path: Path | str | None,
        *,
        validator: Validator | None = None,
    ) -> None:
        """Declare ``specs`` and load the values persisted in ``path`` (None: no persistence).

        A missing file means "all defaults". A file that cannot be parsed, or holds an unknown
        key, a non-number, an out-of-range value or one the validator refuses, raises
        :class:`~service.errors.ConfigError` naming the file, key and value: the registry never
        silently drops what was tuned.
        """
        self._specs: dict[str, ParamSpec] = {}
        for spec in specs:
            if spec.name in self._specs:
                raise ValueError(f"duplicate parameter {spec.name!r}")
            self._specs[spec.name] = spec
        self._path = Path(path) if path is not None else None
        self._validator = validator
        self._values: dict[str, float] = {n: s.default for n, s in self._specs.items()}
        self._subscribers: list[Subscriber] = []
        self._saver: BackgroundSaver | None = None
        self.load_warning: str | None = None
        """Why the file's values could not be expected at all (its directory is missing), or
        None; the daemon says it loudly (log, STATUSTEXT, status file)."""
        if self._path is not None:
            self._load(self._path)
            remove_stale_temps(self._path)

    # -- reading ---------------------------------------------------------------------------

    @property
    def path(self) -> Path | None:
        """The persistence file, or None when changes live in memory only."""
        return self._path

    def names(self) -> list[str]:
        """Parameter names in declaration order."""
        return list(self._specs)

    def __contains__(self, name: object) -> bool:
        return name in self._specs

    def spec(self, name: str) -> ParamSpec:
        """The spec of ``name``; KeyError when unknown."""
        return self._specs[name]

    def get(self, name: str) -> float:
        """Current value of ``name``; KeyError when unknown."""
        return self._values[name]

    def snapshot(self) -> dict[str, float]:
        """A copy of all current values, in declaration order."""
        return dict(self._values)

    def non_defaults(self) -> dict[str, float]:
        """The values that differ from their defaults (what the file holds)."""
        return {n: v for n, v in self._values.items() if v != self._specs[n].default}

    # -- changing --------------------------------------------------------------------------

    def subscribe(self, callback: Subscriber) -> Callable[[], None]:
        """Call ``callback(name, value)`` after each accepted change; returns an unsubscriber.

        An exception in a callback is logged and does not reach the caller of ``set``.
        """
        self._subscribers.append(callback)

        def unsubscribe() -> None:
            if callback in self._subscribers:
                self._subscribers.remove(callback)

        return unsubscribe

    def set(self, name: str, value: object) -> SetResult:
        """Validate, apply, persist and announce one change; never raises for bad input."""
        return self.set_many({name: value})[0]

    def set_many(self, values: Mapping[str, object]) -> list[SetResult]:
        """Judge each key on its own, in order (the validator sees earlier accepted keys);
        persist once, then announce each accepted change. Results are in the input's order."""
        results: list[SetResult] = []
        changed: dict[str, float] = {}
        before = dict(self._values)
        for name, raw in values.items():
            result = self._apply(name, raw)
            results.append(result)
            if result.ok and before.get(result.name) != result.value:
                changed[result.name] = result.value
        if changed and self._saver is not None:
            self._saver.submit(self._file_text())
        elif changed and self._path is not None:
            try:
                self._persist(self._path)
            except OSError as exc:
                self._values = before
                reason = f"not saved: {exc.strerror or exc}"
                _log.error("parameters not saved to %s: %s", self._path, exc)
                results = [
                    SetResult(r.name, False, before[r.name], reason) if r.name in changed else r
                    for r in results
                ]
                return results
        for name, value in changed.items():
            self._notify(name, value)
        return results

    # -- background persistence -----------------------------------------------------------

    @property
    def saver(self) -> BackgroundSaver | None:
        """The background writer once :meth:`persist_in_background` ran, else None."""
        return self._saver

    def persist_in_background(self) -> BackgroundSaver | None:
        """From now on write the file in a worker thread (call on the running event loop).

        `set_many` then returns before the file is written: the saver says when it is. A failed
        write keeps the change in force, is retried, and is reported to the saver's subscribers.
        Returns the saver (None without a file).
        """
        if self._path is not None and self._saver is None:
            self._saver = BackgroundSaver(self._path, asyncio.get_running_loop())
        return self._saver

    def stop_background(self, timeout_s: float) -> bool:
        """Write what is pending, stop the thread, write in `set_many` again; False when the
        pending write did not finish within `timeout_s`."""
        saver, self._saver = self._saver, None
        return True if saver is None else saver.close(timeout_s)

    def _apply(self, name: object, raw: object) -> SetResult:
        if not isinstance(name, str) or name not in self._specs:
            return SetResult(str(name), False, math.nan, "unknown parameter")
        current = self._values[name]
        value, reason = self._judge(self._specs[name], raw)
        if reason is None and self._validator is not None:
            proposed = dict(self._values)
            proposed[name] = value
            try:
                reason = self._validator(name, value, MappingProxyType(proposed))
            except Exception:  # a faulty hook must not take the tuning path down
                _log.exception("parameter validator failed on %s=%r", name, value)
                reason = "validator failed"
        if reason is not None:
            return SetResult(name, False, current, reason)
        self._values[name] = value
        return SetResult(name, True, value, None)

    @staticmethod
    def _judge(spec: ParamSpec, raw: object) -> tuple[float, str | None]:
        if isinstance(raw, bool) or not isinstance(raw, numbers.Real):
            return math.nan, f"must be a number, got {_short(raw)}"
        value = float(raw)
        if not math.isfinite(value):
            return math.nan, f"must be finite, got {value}"
        value = spec.snap(value)
        return value, spec.check(value)

    def _notify(self, name: str, value: float) -> None:
        for callback in list(self._subscribers):
            try:
                callback(name, value)
            except Exception:  # an observer's bug must not undo or block the change
                _log.exception("parameter observer %r failed on %s", callback, name)

    # -- persistence -----------------------------------------------------------------------

    def _load(self, path: Path) -> None:
        data = read_param_file(path)
        if data is None:
            # no file yet is normal (nothing tuned); no directory means a wrong path or an
            # unmounted volume: what was tuned is not there, and the pilot must know
            if not path.parent.is_dir():
                self.load_warning = (
                    f"parameter file {path}: directory {path.parent} does not exist; "
                    "all parameters at their defaults"
                )
            return
        for name, raw in data.items():
            if name not in self._specs:
                raise ConfigError(str(path), name, raw, "unknown parameter")
            value, reason = self._judge(self._specs[name], raw)
            if reason is not None:
                raise ConfigError(str(path), name, raw, reason)
            self._values[name] = value
        if self._validator is not None:
            view = MappingProxyType(self._values)
            for name in data:
                reason = self._validator(name, self._values[name], view)
                if reason is not None:
                    raise ConfigError(str(path), name, data[name], reason)

    def _file_text(self) -> str:
        payload = {
            name: int(v) if self._specs[name].integer else v
            for name, v in sorted(self.non_defaults().items())
        }
        return json.dumps(payload, indent=2, allow_nan=False) + "\n"

    def _persist(self, path: Path) -> None:
        write_atomic(path, self._file_text())


def _fmt(value: float) -> str:
    return f"{value:g}"


def _short(raw: object) -> str:
    text = repr(raw)
    return text if len(text) <= 40 else text[:37] + "..."
