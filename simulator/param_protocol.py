"""The MAVLink parameter protocol over a :class:`ParamStore`, answered the way ArduPilot answers.

As ``libraries/GCS_MAVLink/GCS_Param.cpp`` does:

- PARAM_REQUEST_READ by index (``param_index`` >= 0) or by name (``param_index`` = -1): one
  PARAM_VALUE whose ``param_index`` repeats the request's (-1 is sent as 65535); an unknown
  name or index gets **no answer**.
- PARAM_REQUEST_LIST: every parameter in index order, each PARAM_VALUE with its index.
- PARAM_SET: the value is converted to the parameter's own type (the request's
  ``param_type`` is not looked at) and read back in a PARAM_VALUE with index 65535; an unknown
  name, NaN or infinity gets no answer and changes nothing. A name in ``read_only`` (ArduPilot:
  a parameter flagged read-only, or marked ``@READONLY`` in a defaults file) is refused as
  ``handle_param_set`` refuses it: STATUSTEXT "Param write denied (NAME)" and a PARAM_VALUE
  with the unchanged value.

Values travel as floats with the parameter's MAV_PARAM_TYPE (INT8/INT16/INT32/REAL32).
Addressing (target system/component) is checked by the caller.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mavlink_bridge import mavlink2, statustext
from mavlink_bridge.counters import Counters
from simulator.base.params import ParamStore

__all__ = ["ParamServer", "ParamServerCounters"]

_NO_INDEX = 0xFFFF  # param_index -1 as the uint16 of PARAM_VALUE
_KINDS = ("PARAM_REQUEST_READ", "PARAM_REQUEST_LIST", "PARAM_SET")


@dataclass
class ParamServerCounters(Counters):
    """What the parameter protocol received."""

    reads: int = 0
    lists: int = 0
    sets: int = 0
    unanswered: int = 0  # unknown name or index, or a value that is not finite
    denied: int = 0  # PARAM_SETs of a read-only parameter


def _text(value: object) -> str:
    if isinstance(value, bytes | bytearray):
        value = value.decode("ascii", errors="replace")
    return str(value).split("\x00", 1)[0]


class ParamServer:
    """Answers the parameter messages for ``store`` through ``send``."""

    def __init__(self, store: ParamStore, send: Callable[[Any], None],
                 on_set: Callable[[str, float], None] | None = None) -> None:
        """``on_set(name, stored_value)`` is called after each accepted PARAM_SET."""
        self.store = store
        self.counters = ParamServerCounters()
        self._send = send
        self._on_set = on_set
        self.read_only: set[str] = set()  # refused by PARAM_SET (see the module docstring)

    @staticmethod
    def handles(kind: str) -> bool:
        """True for the message types this server answers."""
        return kind in _KINDS

    def handle(self, msg: Any) -> None:
        """Answer one parameter message (already known to be addressed to us)."""
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_READ":
            self.counters.reads += 1
            self._read(int(msg.param_index), _text(msg.param_id))
        elif kind == "PARAM_REQUEST_LIST":
            self.counters.lists += 1
            for index, name in enumerate(self.store.names):
                self._send_value(name, index)
        elif kind == "PARAM_SET":
            self.counters.sets += 1
            self._set(_text(msg.param_id), float(msg.param_value))

    def _read(self, index: int, name: str) -> None:
        if index != -1:
            found = self.store.at(index)
            if found is None:
                self.counters.unanswered += 1
                return
            self._send_value(found, index)
            return
        if name not in self.store:
            self.counters.unanswered += 1
            return
        self._send_value(name, _NO_INDEX)

    def _set(self, name: str, value: float) -> None:
        if name in self.read_only and name in self.store and math.isfinite(value):
            self.counters.denied += 1
            for text in statustext(f"Param write denied ({name})", mavlink2.MAV_SEVERITY_WARNING):
                self._send(text)
            self._send_value(name, _NO_INDEX)
            return
        stored = self.store.set(name, value)
        if stored is None:
            self.counters.unanswered += 1
            return
        self._send_value(name, _NO_INDEX)
        if self._on_set is not None:
            self._on_set(name, stored)

    def _send_value(self, name: str, index: int) -> None:
        self._send(mavlink2.MAVLink_param_value_message(
            name.encode("ascii"), self.store.get(name), int(self.store.type_of(name)),
            self.store.count, index & 0xFFFF))
