"""Endpoint URLs: ``udpin:HOST:PORT`` (listen) and ``udpout:HOST:PORT`` (fixed peer).

The spelling follows MAVProxy/mavutil connection strings so that operators can reuse what
they already type. IPv6 hosts are written in brackets: ``udpin:[::]:14550``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from mavlink_bridge.errors import EndpointURLError

__all__ = ["EndpointKind", "EndpointURL", "parse_endpoint_url"]


class EndpointKind(enum.StrEnum):
    """How an endpoint finds its peer. Compares equal to the URL scheme string."""

    UDPIN = "udpin"    # bind HOST:PORT, reply to whoever spoke
    UDPOUT = "udpout"  # send to HOST:PORT, receive its replies


@dataclass(frozen=True)
class EndpointURL:
    """A parsed endpoint URL; ``str()`` gives the URL back."""

    kind: EndpointKind
    host: str
    port: int

    def __post_init__(self) -> None:
        # accept the plain scheme string too, so EndpointURL("udpin", ...) keeps working
        object.__setattr__(self, "kind", EndpointKind(self.kind))

    def __str__(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.kind.value}:{host}:{self.port}"


def parse_endpoint_url(text: str) -> EndpointURL:
    """Parse ``udpin:HOST:PORT`` or ``udpout:HOST:PORT``.

    Port 0 is allowed for ``udpin`` (the OS picks a free port; see
    ``MavlinkEndpoint.local_address``), not for ``udpout``.

    Raises:
        EndpointURLError: naming ``text`` and what is wrong with it.
    """
    if not isinstance(text, str):
        raise EndpointURLError(repr(text), "must be a string")
    scheme, sep, rest = text.strip().partition(":")
    if not sep:
        raise EndpointURLError(text, "expected udpin:HOST:PORT or udpout:HOST:PORT")
    try:
        kind = EndpointKind(scheme.lower())
    except ValueError:
        raise EndpointURLError(
            text, f"unknown scheme {scheme!r}, expected udpin or udpout") from None
    host, sep, port_text = rest.rpartition(":")
    if not sep or not host:
        raise EndpointURLError(text, "expected HOST:PORT after the scheme")
    if host.startswith("["):
        if not host.endswith("]") or len(host) < 3:
            raise EndpointURLError(text, "unbalanced brackets around IPv6 host")
        host = host[1:-1]
    elif ":" in host:
        raise EndpointURLError(text, "IPv6 hosts must be written in brackets, e.g. [::1]")
    if any(c.isspace() for c in host) or "/" in host:
        raise EndpointURLError(text, f"invalid host {host!r}")
    if not port_text.isdigit():
        raise EndpointURLError(text, f"port must be a number, got {port_text!r}")
    port = int(port_text)
    if port > 65535 or (port == 0 and kind is EndpointKind.UDPOUT):
        low = 0 if kind is EndpointKind.UDPIN else 1
        raise EndpointURLError(text, f"port must be in {low}..65535, got {port}")
    return EndpointURL(kind, host, port)
