"""The guard of `make check` (tests/support/no_io.py) refuses network sockets and processes, and
lets an event loop's own socket pair through."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from tests.support import no_io
from tests.support.run_check import SHARDS, _counts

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


def test_the_shards_are_disjoint_and_hold_every_listed_file() -> None:
    folders = [folder for shard in SHARDS for folder in shard]
    assert len(folders) == len(set(folders))
    listed = no_io.NEEDS_IO_FILES | no_io.LONG_FLIGHTS | set(no_io.NEEDS_IO_TESTS)
    assert all(any(path.startswith(folder) for folder in folders) for path in listed)


def test_the_counts_of_a_shard_are_read_from_its_closing_line() -> None:
    output = "....F\nFAILED tests/x.py::t - 1 passed in a message\n" \
             "1 failed, 880 passed, 1 skipped, 242 deselected, 2 errors in 93.49s (0:01:33)\n"
    assert _counts(output) == {"failed": 1, "passed": 880, "skipped": 1, "deselected": 242,
                               "errors": 2}
