"""The allocator's exception types: one base, one subclass for bad vehicle configuration."""

from __future__ import annotations

from typing import Final

__all__ = ["NO_VALUE", "AllocatorError", "VehicleConfigError"]


class _NoValue:
    """Marks a config error that has no offending value to show (e.g. a missing key)."""

    def __repr__(self) -> str:
        return "<no value>"


NO_VALUE: Final = _NoValue()


class AllocatorError(Exception):
    """Base of every error the allocator raises (bad input wrench, bad configuration)."""


class VehicleConfigError(AllocatorError, ValueError):
    """A vehicle description that cannot be used.

    ``str()`` is ``"<file>: <key.path>: <reason>, got <value>"`` so a command-line tool can print
    it as its one line of diagnosis. The parts stay available as fields.
    """

    def __init__(self, path: str, key: str, reason: str, value: object = NO_VALUE) -> None:
        self.path = path
        self.key = key
        self.reason = reason
        self.value = value
        text = f"{path}: {key}: {reason}"
        if value is not NO_VALUE:
            text += f", got {value!r}"
        super().__init__(text)
