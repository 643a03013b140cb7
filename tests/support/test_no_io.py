"""The guard of `make check` (tests/support/no_io.py) refuses network sockets and processes, and
lets an event loop's own socket pair through."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from tests.support import no_io

REPO = Path(__file__).resolve().parents[2]


def test_internet_sockets_are_refused_in_process_pairs_are_not() -> None:
    for family in (socket.AF_INET, socket.AF_INET6):
        with pytest.raises(no_io.IOForbidden, match="make check"):
            no_io._GuardedSocket(family, socket.SOCK_DGRAM)
    with pytest.raises(no_io.IOForbidden):
        no_io._GuardedSocket()  # the default family is AF_INET
    unix = no_io._GuardedSocket(socket.AF_UNIX, socket.SOCK_STREAM)
    unix.close()
    a, b = socket.socketpair()
    adopted = no_io._GuardedSocket(a.family, a.type, 0, a.detach())  # as socketpair() does
    adopted.close()
    b.close()


def test_processes_are_refused() -> None:
    with pytest.raises(no_io.IOForbidden, match="subprocess"):
        no_io._GuardedPopen(["true"])


def test_every_listed_file_exists() -> None:
    listed = no_io.NEEDS_IO_FILES | no_io.LONG_FLIGHTS | set(no_io.NEEDS_IO_TESTS)
    assert listed and all((REPO / path).is_file() for path in listed)
