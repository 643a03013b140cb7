"""Endpoint URL parsing."""

from __future__ import annotations

import pytest

from mavlink_bridge import EndpointKind, EndpointURL, EndpointURLError, parse_endpoint_url


@pytest.mark.parametrize(
    ("text", "kind", "host", "port"),
    [
        ("udpin:0.0.0.0:14550", EndpointKind.UDPIN, "0.0.0.0", 14550),
        ("udpout:127.0.0.1:14551", EndpointKind.UDPOUT, "127.0.0.1", 14551),
        ("udpin:127.0.0.1:0", EndpointKind.UDPIN, "127.0.0.1", 0),
        ("udpout:localhost:65535", EndpointKind.UDPOUT, "localhost", 65535),
        ("udpin:[::1]:14550", EndpointKind.UDPIN, "::1", 14550),
        ("  UDPIN:0.0.0.0:1 ", EndpointKind.UDPIN, "0.0.0.0", 1),
    ],
)
def test_good_urls(text: str, kind: EndpointKind, host: str, port: int) -> None:
    url = parse_endpoint_url(text)
    assert (url.kind, url.host, url.port) == (kind, host, port)
    assert parse_endpoint_url(str(url)) == url


def test_kind_compares_to_the_scheme_string_and_accepts_it() -> None:
    assert parse_endpoint_url("udpin:0.0.0.0:14550").kind == "udpin"
    url = EndpointURL("udpout", "127.0.0.1", 1)  # type: ignore[arg-type]
    assert url.kind is EndpointKind.UDPOUT


@pytest.mark.parametrize(
    "text",
    [
        "",
        "udpin",
        "udp:127.0.0.1:14550",
        "tcp:127.0.0.1:5760",
        "udpin:127.0.0.1",
        "udpin::14550",
        "udpin:127.0.0.1:port",
        "udpin:127.0.0.1:-1",
        "udpin:127.0.0.1:70000",
        "udpout:127.0.0.1:0",
        "udpin:::1:14550",
        "udpin:[::1:14550",
        "udpin:bad host:1",
    ],
)
def test_bad_urls_name_the_text(text: str) -> None:
    with pytest.raises(EndpointURLError) as info:
        parse_endpoint_url(text)
    assert repr(text) in str(info.value)
    assert info.value.text == text
    assert isinstance(info.value, ValueError)
