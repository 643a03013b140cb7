"""pytest plugin of `make check`: a test that opens a network socket or starts a process fails.

`make check` runs `pytest -p tests.support.no_io` over the unit and property tests; with this
plugin loaded, creating an internet socket (`AF_INET`, `AF_INET6`: UDP or TCP, loopback
included) or a child process (`subprocess`, `os.fork`, `asyncio` subprocesses, which go through
`subprocess.Popen`) raises `IOForbidden`, so the inner loop stays honest about what it runs: such
a test belongs to `make test` only. An in-process socket pair (`AF_UNIX`, as an asyncio event
loop makes for its own wake-ups) is not I/O to anything and stays allowed.

The tests of the folders `make check` names that do open sockets or start processes are listed
below, a whole file or the test functions of a file, and deselected, as are the assists'
closed-loop flights (no I/O, but a minute of the inner loop's time); a listed file that no
longer exists stops the run, so the list cannot rot silently. A new test that does I/O in one of
those folders fails under this plugin with `IOForbidden`: list it here.
"""

from __future__ import annotations

import os
import socket
import subprocess
from pathlib import Path
from typing import Any

import pytest

__all__ = ["IOForbidden"]

_NETWORK_FAMILIES = frozenset({socket.AF_INET, socket.AF_INET6})

#: Closed-loop flights on simulated time (tens of seconds of flight each, about a minute in all):
#: no I/O, but not unit tests either; `make test` runs them.
LONG_FLIGHTS = frozenset({
    "tests/assist/test_assist_attitude_loop.py",
    "tests/assist/test_assist_coupling.py",
    "tests/assist/test_assist_depth_loop.py",
    "tests/assist/test_assist_family.py",
    "tests/assist/test_assist_guard_loop.py",
})
#: Files whose tests (nearly) all talk UDP or TCP, or run a process.
NEEDS_IO_FILES = frozenset({
    "tests/autopilot/test_ftp_client.py",
    "tests/autopilot/test_setup_autopilot_sim.py",
    "tests/autopilot/test_setup_cli.py",
    "tests/mavlink_bridge/test_bridge_endpoint.py",
    "tests/mavlink_bridge/test_bridge_send_as.py",
    "tests/service/test_daemon_task_crash.py",
    "tests/service/test_mqtt_hostile.py",
    "tests/service/test_mqtt_link.py",
    "tests/service/test_run_cli.py",
    "tests/simulator/test_sim_ardusub_commands.py",
    "tests/simulator/test_sim_ardusub_mixer.py",
    "tests/simulator/test_sim_ardusub_rc.py",
    "tests/simulator/test_sim_autopilot.py",
    "tests/simulator/test_sim_cli.py",
    "tests/simulator/test_sim_ftp.py",
    "tests/simulator/test_sim_lockstep.py",
    "tests/simulator/test_sim_params.py",
    "tests/simulator/test_sim_script.py",
    "tests/simulator/test_sim_streams.py",
})
#: Files of which only these test functions do.
NEEDS_IO_TESTS: dict[str, frozenset[str]] = {
    "tests/allocator/test_vehicle_reference.py": frozenset({
        "test_import_allocator_does_not_import_pydantic"}),
    "tests/mavlink_bridge/test_bridge_fast_codec.py": frozenset({
        "test_endpoint_send_fields_is_send_of_the_message",
        "test_endpoint_send_fields_signs_when_signing"}),
    "tests/mavlink_bridge/test_bridge_log_setup.py": frozenset({
        "test_auto_is_plain_text_when_stderr_is_another_file",
        "test_auto_prefixes_when_stderr_is_the_journal_stream", "test_json_lines_from_a_process"}),
    "tests/mavlink_bridge/test_bridge_router.py": frozenset({
        "test_autopilot_heartbeat_reaches_gcs_unchanged", "test_consumption_is_configurable",
        "test_gcs_traffic_is_consumed_targeted_or_forwarded",
        "test_own_frames_looping_back_are_dropped",
        "test_shared_link_forwards_to_the_other_peers_only"}),
    "tests/mavlink_bridge/test_bridge_signing.py": frozenset({
        "test_optional_signing_accepts_unsigned_but_not_bad_signatures",
        "test_outgoing_frames_are_signed", "test_replay_is_rejected_even_from_another_port",
        "test_signed_accepted_unsigned_and_wrong_key_rejected", "test_verifier_rules"}),
    "tests/service/test_cli_surface.py": frozenset({
        "test_piped_into_head_no_traceback", "test_subcommands_are_listed_in_order_of_use"}),
    "tests/service/test_params_file.py": frozenset({
        "test_sigkill_mid_write_leaves_old_or_new_complete_file"}),
    "tests/service/test_systemd_unit.py": frozenset({"test_systemd_analyze_verify"}),
    "tests/service/test_tools_cli.py": frozenset({"test_envelope_writes_a_png"}),
    "tests/service/test_version.py": frozenset({
        "test_version_option_prints_the_installed_release"}),
    "tests/simulator/test_sim_battery.py": frozenset({
        "test_reported_like_ardusub_and_intervals_honoured"}),
}


class IOForbidden(RuntimeError):
    """A test of the `make check` set opened a socket or started a process."""

    def __init__(self, what: str) -> None:
        super().__init__(f"{what}: `make check` runs only tests that open no socket and start no "
                         "process; run this one with `make test`")
        self.what = what


class _GuardedSocket(socket.socket):
    def __init__(self, family: Any = -1, type: Any = -1, proto: int = -1,
                 fileno: Any = None) -> None:
        # a socket built around an existing descriptor (socketpair, accept) was checked when made
        if fileno is None and (socket.AF_INET if family == -1 else family) in _NETWORK_FAMILIES:
            raise IOForbidden(f"socket({socket.AddressFamily(family if family != -1 else 2)!r})")
        super().__init__(family, type, proto, fileno)


def _no_process(*_args: Any, **_kwargs: Any) -> Any:
    raise IOForbidden("a child process")


class _GuardedPopen(subprocess.Popen):  # type: ignore[type-arg]
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        raise IOForbidden(f"subprocess {args[0] if args else kwargs.get('args')!r}")


def pytest_configure(config: pytest.Config) -> None:
    """Check the lists, then install the guards before any test module is imported."""
    root = Path(str(config.rootpath))
    listed = NEEDS_IO_FILES | LONG_FLIGHTS | set(NEEDS_IO_TESTS)
    missing = sorted(p for p in listed if not (root / p).exists())
    if missing:
        raise pytest.UsageError(f"tests/support/no_io.py lists files that do not exist: {missing}")
    socket.socket = _GuardedSocket  # type: ignore[misc]
    subprocess.Popen = _GuardedPopen  # type: ignore[misc]
    os.fork = _no_process
    if hasattr(os, "posix_spawn"):
        os.posix_spawn = _no_process


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Deselect the listed tests."""
    root = Path(str(config.rootpath))
    keep: list[pytest.Item] = []
    dropped: list[pytest.Item] = []
    for item in items:
        path = Path(str(item.path)).relative_to(root).as_posix()
        name = getattr(item, "originalname", item.name)
        if path in NEEDS_IO_FILES or path in LONG_FLIGHTS or name in NEEDS_IO_TESTS.get(path, ()):
            dropped.append(item)
        else:
            keep.append(item)
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = keep
