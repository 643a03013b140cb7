"""Exceptions of the simulator: one base, :class:`SimulatorError`."""

from __future__ import annotations

from allocator.errors import config_error_text

__all__ = ["SimConfigError", "SimulatorError"]


class SimulatorError(Exception):
    """Base of every error raised by :mod:`simulator`."""


class SimConfigError(SimulatorError, ValueError):
    """A simulation config that cannot be used.

    ``str()`` is ``"<file>: <key.path>: <reason>, got <value>"``; the parts are kept as fields.
    """

    def __init__(self, path: str, key: str, value: object, reason: str) -> None:
        self.path = path
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(config_error_text(path, key, value, reason))
