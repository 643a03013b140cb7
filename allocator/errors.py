"""The allocator's exception types: one base, one subclass for bad vehicle configuration.

:func:`config_error_text` is the one formatting of a configuration error line, shared by every
package's configuration error (the vehicle file here, the daemon config in `service`, the
simulation config in `simulator`), so a huge offending value is never printed whole.
"""

from __future__ import annotations

import reprlib
from typing import Final

__all__ = ["MAX_VALUE_CHARS", "NO_VALUE", "AllocatorError", "VehicleConfigError",
           "config_error_text", "short_repr"]

MAX_VALUE_CHARS: Final = 200
"""Longest shown repr of an offending value (a whole file's worth would bury the line)."""


class _NoValue:
    """Marks a config error that has no offending value to show (e.g. a missing key)."""

    def __repr__(self) -> str:
        return "<no value>"


NO_VALUE: Final = _NoValue()

# reprlib looks at a bounded number of elements and levels: the cost of showing a value does
# not grow with the value (a mapping of a million keys is shown as its first few)
_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxdict = _REPR.maxlist = _REPR.maxtuple = _REPR.maxset = 8
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = 160


def short_repr(value: object) -> str:
    """``repr(value)`` bounded to :data:`MAX_VALUE_CHARS` characters (elided with ``...``)."""
    text = _REPR.repr(value)
    if len(text) > MAX_VALUE_CHARS:
        text = text[: MAX_VALUE_CHARS - 3] + "..."
    return text


def config_error_text(path: str, key: str, value: object, reason: str) -> str:
    """``"<file>: <key.path>: <reason>, got <value>"`` (no ``got`` part for :data:`NO_VALUE`)."""
    text = f"{path}: {key}: {reason}"
    if value is not NO_VALUE:
        text += f", got {short_repr(value)}"
    return text


class AllocatorError(Exception):
    """Base of every error the allocator raises (bad input wrench, bad configuration)."""


class VehicleConfigError(AllocatorError, ValueError):
    """A vehicle description that cannot be used.

    ``str()`` is ``"<file>: <key.path>: <reason>, got <value>"`` so a command-line tool can print
    it as its one line of diagnosis. The parts stay available as fields. The arguments come in
    the order of every configuration error of the product (file, key, value, reason); the value
    is :data:`NO_VALUE` when there is none to show.
    """

    def __init__(self, path: str, key: str, value: object, reason: str) -> None:
        self.path = path
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(config_error_text(path, key, value, reason))
