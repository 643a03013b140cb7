"""Exceptions of the `service` package: one base, flat subclasses that build their own message."""

from __future__ import annotations

from allocator.errors import config_error_text

__all__ = ["ConfigError", "ServiceError"]


class ServiceError(Exception):
    """Base of every error the daemon's own code raises."""


class ConfigError(ServiceError, ValueError):
    """A configuration file (or command-line override) holds an invalid value.

    ``str(err)`` is one line, ``"<file>: <key.path>: <reason>, got <value>"``, which the CLI prints
    before exiting with status 2 (a long value shortened, ``allocator.errors.short_repr``). The
    parts stay available as fields for callers and tests.
    """

    def __init__(self, path: str, key: str, value: object, reason: str) -> None:
        self.path = str(path)
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(config_error_text(self.path, key, value, reason))
