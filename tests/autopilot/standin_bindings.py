"""The bindings of rovalloc.lua's ArduSub stand-in that check arguments as the C side does, the
records of what the script did, and its parameters (`param:*`, `Parameter()`).

ArduPilot's generated bindings are luaL_checkinteger plus a range check; a binding's luaL_error
is a Lua error in the calling script (`BindingError`). Parameters: `param:add_table` /
`param:add_param` declare the script's table (key 0..200, at most 63 entries, names of at most 16
characters), values saved in the autopilot's storage win over add_param's defaults, and a
`Parameter()` handle is bound by :init(name).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["BindingError", "NamedFloat", "OutputWrite", "ScriptParameters", "Text", "argcount",
           "integer_arg"]


class BindingError(Exception):
    """What a binding's luaL_error is: a Lua error in the calling script."""


def integer_arg(value: Any, lo: int, hi: int, what: str) -> int:
    """luaL_checkinteger plus the generated bindings' range check."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise BindingError(f"{what}: number expected, got {value!r}")
    if isinstance(value, float):
        if not math.isfinite(value) or not value.is_integer():
            raise BindingError(f"{what}: number has no integer representation ({value})")
        value = int(value)
    if not lo <= value <= hi:
        raise BindingError(f"{what}: out of range ({value})")
    return int(value)


def argcount(args: tuple[Any, ...], n: int, what: str) -> None:
    if len(args) != n:
        raise BindingError(f"{what}: expected {n} arguments, got {len(args)}")


@dataclass(frozen=True)
class OutputWrite:
    t_ms: int
    chan: int  # 0-based, as the binding takes it
    pwm: int
    timeout_ms: int


@dataclass(frozen=True)
class Text:
    t_ms: int
    severity: int
    text: str


@dataclass(frozen=True)
class NamedFloat:
    t_ms: int
    name: str
    value: float


class ScriptParameters:
    """The autopilot's parameters as the script reaches them."""

    def __init__(self, params: dict[str, float], stored: dict[str, float], lua: Any,
                 maybe_fail: Callable[[str], None]) -> None:
        self.params = params
        # Values saved in the autopilot's storage: they win over add_param's defaults.
        self.stored = stored
        self.tables: dict[int, tuple[str, int]] = {}
        self.table_params: list[tuple[int, int, str, float]] = []
        self._lua = lua
        self._maybe_fail = maybe_fail

    def bindings(self) -> dict[str, Any]:
        """The `param` table's functions."""
        return {"add_table": self._add_table, "add_param": self._add_param,
                "get": self._param_get, "set": self._param_set}

    def _add_table(self, _self: Any, *args: Any) -> bool:
        argcount(args, 3, "param:add_table")
        key = integer_arg(args[0], 0, 200, "add_table key")
        n = integer_arg(args[2], 1, 63, "add_table count")
        prefix = str(args[1])
        if key in self.tables and self.tables[key][0] != prefix:
            return False
        self.tables[key] = (prefix, n)
        return True

    def _add_param(self, _self: Any, *args: Any) -> bool:
        argcount(args, 4, "param:add_param")
        key = integer_arg(args[0], 0, 200, "add_param key")
        index = integer_arg(args[1], 1, 63, "add_param index")
        name, default = str(args[2]), float(args[3])
        if key not in self.tables:
            return False
        prefix, n = self.tables[key]
        full = prefix + name
        taken = any(k == key and i == index for k, i, _, _ in self.table_params)
        if index > n or len(full) > 16 or taken:
            return False
        self.table_params.append((key, index, full, default))
        # A value the test set before load stands for one in storage, like `stored`.
        self.params[full] = self.stored.get(full, self.params.get(full, default))
        return True

    def _param_get(self, _self: Any, *args: Any) -> float | None:
        argcount(args, 1, "param:get")
        return self.params.get(str(args[0]))

    def _param_set(self, _self: Any, *args: Any) -> bool:
        argcount(args, 2, "param:set")
        name = str(args[0])
        if name not in self.params:
            return False
        self.params[name] = float(args[1])
        return True

    def parameter(self, *args: Any) -> Any:
        """Parameter(): a handle bound by :init(name), read by :get(), written by :set(v)."""
        argcount(args, 0, "Parameter")
        handle = self._lua.table_from({})
        bound: list[str] = []

        def init(_self: Any, name: str) -> bool:
            if name not in self.params:
                return False
            bound[:] = [name]
            return True

        def get(_self: Any) -> float | None:
            if not bound:
                raise BindingError("Parameter:get on an unbound handle")
            self._maybe_fail("Parameter:get")
            return self.params.get(bound[0])

        def set_(_self: Any, value: float) -> bool:
            if not bound:
                raise BindingError("Parameter:set on an unbound handle")
            self.params[bound[0]] = float(value)
            return True

        handle.init, handle.get, handle.set = init, get, set_
        return handle
