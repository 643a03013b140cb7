"""Exceptions of the MAVLink bridge: one base, :class:`BridgeError`."""

from __future__ import annotations

__all__ = ["BridgeError", "EndpointURLError", "SigningKeyError"]


class BridgeError(Exception):
    """Base of every error raised by :mod:`mavlink_bridge`."""


class EndpointURLError(BridgeError, ValueError):
    """An endpoint URL that cannot be parsed; ``text`` is the offending URL."""

    def __init__(self, text: str, reason: str) -> None:
        self.text = text
        self.reason = reason
        super().__init__(f"bad MAVLink endpoint URL {text!r}: {reason}")


class SigningKeyError(BridgeError):
    """A signing key file that must not be used; ``path`` names it."""

    def __init__(self, path: str, reason: str) -> None:
        self.path = path
        self.reason = reason
        super().__init__(f"{path}: {reason}")
