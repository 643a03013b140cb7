"""An autopilot's parameter store as ArduPilot keeps it: named, typed, in a fixed order.

ArduPilot stores each parameter with a type (``AP_Int8``, ``AP_Int16``, ``AP_Int32``,
``AP_Float``) and reports it over MAVLink as a float with MAV_PARAM_TYPE_INT8/INT16/INT32/REAL32
(MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT: the value, not its bytes). A value being set is converted
the way ``AP_Param::set_float`` (libraries/AP_Param/AP_Param.cpp) does: NaN and infinity are
refused; for an integer type 0.01 is added away from zero, the result is constrained to the
type's range and truncated.

Some parameters take effect only at the next boot (``reboot_required``, e.g. ``SCR_ENABLE``):
:meth:`ParamStore.in_force` gives the value the running system uses, :meth:`ParamStore.boot`
takes the snapshot a (re)boot would. A parameter can be *known but absent* (a Lua script's
table before the script runs): it keeps a saved value, does not exist for the protocol, and
appears, at the end of the index order, when :meth:`ParamStore.show` is called.
"""

from __future__ import annotations

import enum
import math
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

from mavlink_bridge import mavlink2
from simulator.base.errors import SimulatorError

__all__ = [
    "PARAM_ID_LEN",
    "ParamError",
    "ParamSpec",
    "ParamStore",
    "ParamType",
    "convert_value",
    "parse_param_assignment",
]

PARAM_ID_LEN = 16  # PARAM_VALUE.param_id


class ParamError(SimulatorError, ValueError):
    """A parameter name or value the store cannot take."""


class ParamType(enum.IntEnum):
    """MAV_PARAM_TYPE of the four types ArduPilot parameters have."""

    INT8 = int(mavlink2.MAV_PARAM_TYPE_INT8)
    INT16 = int(mavlink2.MAV_PARAM_TYPE_INT16)
    INT32 = int(mavlink2.MAV_PARAM_TYPE_INT32)
    REAL32 = int(mavlink2.MAV_PARAM_TYPE_REAL32)


_INT_RANGES = {
    ParamType.INT8: (-(2**7), 2**7 - 1),
    ParamType.INT16: (-(2**15), 2**15 - 1),
    ParamType.INT32: (-(2**31), 2**31 - 1),
}


def convert_value(value: float, ptype: ParamType) -> float | None:
    """``value`` as a parameter of ``ptype`` would store it; None for NaN or infinity."""
    if not math.isfinite(value):
        return None
    if ptype is ParamType.REAL32:
        return float(_float32(value))
    low, high = _INT_RANGES[ptype]
    nudged = value + (0.01 if value >= 0 else -0.01)
    return float(math.trunc(min(max(nudged, low), high)))


def _float32(value: float) -> float:
    try:
        packed: float = struct.unpack("<f", struct.pack("<f", value))[0]
    except OverflowError:
        return math.copysign(3.4028234663852886e38, value)
    return packed


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: its name, type, default and whether it takes effect only at boot."""

    name: str
    type: ParamType
    default: float
    reboot_required: bool = False

    def __post_init__(self) -> None:
        if not 1 <= len(self.name) <= PARAM_ID_LEN or not self.name.isascii():
            raise ParamError(f"parameter name must be 1..{PARAM_ID_LEN} ASCII characters, "
                             f"got {self.name!r}")


class ParamStore:
    """Typed parameter values in index order; see the module docstring."""

    def __init__(self, specs: Iterable[ParamSpec], *, absent: Iterable[str] = ()) -> None:
        self._specs: dict[str, ParamSpec] = {}
        for spec in specs:
            if spec.name in self._specs:
                raise ParamError(f"parameter {spec.name} declared twice")
            self._specs[spec.name] = spec
        self._values = {name: self._convert(spec, spec.default)
                        for name, spec in self._specs.items()}
        hidden = set(absent)
        self._order: list[str] = [name for name in self._specs if name not in hidden]
        self._index = {name: i for i, name in enumerate(self._order)}
        self._boot: dict[str, float] = {}
        # the value in use of every declared parameter, kept current by every write: the
        # simulated autopilot reads dozens of them per physics step
        self._in_force: dict[str, float] = {}
        self.boot()

    @staticmethod
    def _convert(spec: ParamSpec, value: float) -> float:
        stored = convert_value(value, spec.type)
        if stored is None:
            raise ParamError(f"{spec.name}: value must be finite, got {value!r}")
        return stored

    # ---------------------------------------------------------------- the protocol's view

    def __contains__(self, name: object) -> bool:
        return name in self._index

    @property
    def count(self) -> int:
        """How many parameters exist now (PARAM_VALUE.param_count)."""
        return len(self._order)

    @property
    def names(self) -> tuple[str, ...]:
        """The existing parameters in index order."""
        return tuple(self._order)

    def index_of(self, name: str) -> int:
        """The index of an existing parameter (KeyError if it does not exist)."""
        return self._index[name]

    def at(self, index: int) -> str | None:
        """The name at ``index``, or None."""
        return self._order[index] if 0 <= index < len(self._order) else None

    def type_of(self, name: str) -> ParamType:
        """The type of a known parameter (KeyError if unknown)."""
        return self._specs[name].type

    def get(self, name: str) -> float:
        """The stored value of a known parameter, present or not (KeyError if unknown)."""
        return self._values[name]

    def set(self, name: str, value: float) -> float | None:
        """Store ``value`` in an existing parameter; the stored value, or None if refused."""
        if name not in self._index:
            return None
        stored = convert_value(value, self._specs[name].type)
        if stored is not None:
            self._store(name, stored)
        return stored

    def _store(self, name: str, stored: float) -> None:
        self._values[name] = stored
        if name not in self._boot:
            self._in_force[name] = stored

    # ---------------------------------------------------------------- the system's view

    def knows(self, name: str) -> bool:
        """True for every declared parameter, present or absent."""
        return name in self._specs

    def preset(self, name: str, value: float) -> float:
        """Set a declared parameter, present or absent (configuration before boot).

        Raises:
            ParamError: unknown name or a value that is not finite.
        """
        spec = self._specs.get(name)
        if spec is None:
            raise ParamError(f"unknown parameter {name!r}")
        self._store(name, self._convert(spec, value))
        return self._values[name]

    def show(self, names: Iterable[str]) -> None:
        """Make absent parameters exist (appended to the index order), keeping their values."""
        for name in names:
            if name in self._specs and name not in self._index:
                self._index[name] = len(self._order)
                self._order.append(name)

    def hide(self, names: Iterable[str]) -> None:
        """Make parameters absent again (their values are kept)."""
        gone = set(names)
        self._order = [name for name in self._order if name not in gone]
        self._index = {name: i for i, name in enumerate(self._order)}

    def boot(self) -> None:
        """Take the values of the boot-time parameters that the system now runs with."""
        self._boot = {name: self._values[name] for name, spec in self._specs.items()
                      if spec.reboot_required}
        self._in_force.clear()
        self._in_force.update(self._values)

    def in_force(self, name: str) -> float:
        """The value in use: the value at boot for a boot-time parameter, else the stored one."""
        return self._in_force[name]

    @property
    def in_force_values(self) -> Mapping[str, float]:
        """Every declared parameter's value in use, a read-only view that follows changes."""
        return MappingProxyType(self._in_force)

    def pending_reboot(self) -> list[str]:
        """Boot-time parameters whose stored value differs from the one in force."""
        return [name for name, value in self._boot.items() if self._values[name] != value]

    def snapshot(self) -> Mapping[str, float]:
        """Every existing parameter and its value, in index order."""
        return {name: self._values[name] for name in self._order}


def parse_param_assignment(text: str) -> tuple[str, float]:
    """``"NAME=VALUE"`` (a command-line ``--param``) → (name, value).

    Raises:
        ParamError: no ``=``, an empty or over-long name, or a value that is not a finite number.
    """
    name, sep, raw = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise ParamError(f"expected NAME=VALUE, got {text!r}")
    if len(name) > PARAM_ID_LEN or not name.isascii():
        raise ParamError(f"parameter name must be 1..{PARAM_ID_LEN} ASCII characters, "
                         f"got {name!r}")
    try:
        value = float(raw)
    except ValueError:
        raise ParamError(f"{name}: value must be a number, got {raw.strip()!r}") from None
    if not math.isfinite(value):
        raise ParamError(f"{name}: value must be finite, got {raw.strip()!r}")
    return name, value
