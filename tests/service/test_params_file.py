"""ParameterRegistry persistence: the file, atomic writes (SIGKILL mid-write), background saves."""

from __future__ import annotations

import json
import logging
import os
import random
import signal
import stat
import subprocess
import sys
import textwrap
import time
from collections.abc import Mapping
from pathlib import Path

import pytest

from service.errors import ConfigError
from service.params.registry import ParameterRegistry, ParamSpec
from tests.service.param_specs import registry

# -- persistence ---------------------------------------------------------------------------


def test_missing_file_is_all_defaults_and_nothing_is_written_until_a_change(
    tmp_path: Path,
) -> None:
    path = tmp_path / "sub" / "params.json"
    reg = registry(path)
    assert reg.snapshot() == registry().snapshot()
    assert not path.exists()
    assert reg.set("GAIN", 0.75).ok
    assert json.loads(path.read_text()) == {"GAIN": 0.75}


def test_round_trip_holds_only_non_defaults(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    reg = registry(path)
    reg.set_many({"GAIN": 0.125, "COUNT": 9, "MODE": 0})
    reg.set("GAIN", 0.5)  # back to its default: leaves the file
    text = path.read_text()
    assert json.loads(text) == {"COUNT": 9, "MODE": 0}
    assert '"COUNT": 9' in text  # integers as JSON integers
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    again = registry(path)
    assert again.snapshot() == reg.snapshot()
    assert list(tmp_path.iterdir()) == [path]  # no temporary files left


@pytest.mark.parametrize(
    ("content", "key", "fragment"),
    [
        ("{not json", "(file)", "JSON"),
        ("", "(file)", "JSON"),
        ("[1, 2]", "(file)", "object"),
        ('{"GAIN": 0.3, "OLD_NAME": 1}', "OLD_NAME", "unknown"),
        ('{"GAIN": 3}', "GAIN", "out of range"),
        ('{"GAIN": "0.3"}', "GAIN", "number"),
        ('{"GAIN": NaN}', "GAIN", "finite"),
        ('{"COUNT": 2.5}', "COUNT", "whole"),
    ],
)
def test_bad_file_is_an_error_not_a_reset(
    tmp_path: Path, content: str, key: str, fragment: str
) -> None:
    path = tmp_path / "params.json"
    path.write_text(content)
    with pytest.raises(ConfigError) as info:
        registry(path)
    err = info.value
    assert err.path == str(path) and err.key == key and fragment in err.reason
    assert str(err).startswith(f"{path}: {key}: ")
    assert path.read_text() == content  # untouched


def test_value_the_validator_refuses_in_the_file_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    path.write_text('{"LIMIT_N": 20}')

    def validator(name: str, value: float, proposed: Mapping[str, float]) -> str | None:
        return "too low" if proposed["LIMIT_N"] < 30 else None

    with pytest.raises(ConfigError, match="LIMIT_N: too low, got 20"):
        registry(path, validator=validator)


def test_unwritable_file_refuses_the_change(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    directory = tmp_path / "state"
    directory.mkdir()
    reg = registry(directory / "params.json")
    directory.rmdir()
    directory.write_text("now a file: every write fails")  # root ignores permission bits
    calls: list[str] = []
    reg.subscribe(lambda n, v: calls.append(n))
    with caplog.at_level(logging.ERROR):
        results = reg.set_many({"GAIN": 0.2, "NOPE": 1})
    assert not results[0].ok and results[0].reason is not None
    assert results[0].reason.startswith("not saved")
    assert results[1].reason == "unknown parameter"
    assert reg.get("GAIN") == 0.5 and calls == []


def test_stale_temporary_files_are_removed_at_load(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    path.write_text('{"GAIN": 0.25}')
    stale = tmp_path / ".params.json.abc123.tmp"
    stale.write_text('{"GAIN": 0.9')
    other = tmp_path / "keep.tmp"
    other.write_text("")
    assert registry(path).get("GAIN") == 0.25
    assert not stale.exists() and other.exists()


_WRITER = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    from service.params.registry import ParameterRegistry, ParamSpec
    specs = [ParamSpec("A", 0, 0, 1e9, "a", integer=True), ParamSpec("B", 0, 0, 1e9, "b",
             integer=True), ParamSpec("PAD", 0, 0, 1e9, "p")]
    reg = ParameterRegistry(specs, Path(sys.argv[1]))
    i = int(reg.get("A"))
    print("ready", flush=True)
    while True:
        i += 1
        # A and B always change together: a torn write would show A != B
        results = reg.set_many({"A": i, "B": i, "PAD": i + 0.123456789})
        assert all(r.ok for r in results), results
    """
)


def test_sigkill_mid_write_leaves_old_or_new_complete_file(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    specs = [
        ParamSpec("A", 0, 0, 1e9, "a", integer=True),
        ParamSpec("B", 0, 0, 1e9, "b", integer=True),
        ParamSpec("PAD", 0, 0, 1e9, "p"),
    ]
    rng = random.Random(1234)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    last_a = 0
    for _ in range(8):
        proc = subprocess.Popen(
            [sys.executable, "-c", _WRITER, str(path)], env=env, stdout=subprocess.PIPE
        )
        try:
            assert proc.stdout is not None and proc.stdout.readline() == b"ready\n"
            time.sleep(rng.uniform(0.02, 0.2))
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=10)
        reg = ParameterRegistry(specs, path)  # raises if the file were torn or invalid
        a = reg.get("A")
        assert a == reg.get("B")
        assert reg.get("PAD") == a + 0.123456789
        assert a >= last_a  # never rolled back past a completed write
        last_a = int(a)
    assert last_a > 0


# -- background persistence (the daemon's mode) ----------------------------------------------


async def test_background_writes_coalesce_and_end_with_the_last_values(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    reg = registry(path)
    saver = reg.persist_in_background()
    assert saver is not None
    writes: list[tuple[int, str | None]] = []
    saver.subscribe(lambda gen, err: writes.append((gen, err)))
    started = time.monotonic()
    for i in range(200):
        assert reg.set("COUNT", i % 11).ok and reg.set("GAIN", i / 256).ok
    assert time.monotonic() - started < 0.5  # nothing waited for the disk
    assert reg.get("GAIN") == 199 / 256  # in force at once
    assert await saver.wait() is None
    assert json.loads(path.read_text()) == {"COUNT": 199 % 11, "GAIN": 199 / 256}
    assert saver.saved_generation == saver.generation == 400
    assert 1 <= len(writes) < 400 and writes[-1] == (400, None)  # coalesced
    assert reg.stop_background(2.0)
    assert reg.set("GAIN", 0.25).ok  # written in set() again
    assert json.loads(path.read_text())["GAIN"] == 0.25


async def test_background_write_failure_keeps_the_change_and_says_why(tmp_path: Path) -> None:
    directory = tmp_path / "state"
    directory.mkdir()
    reg = registry(directory / "params.json")
    directory.rmdir()
    directory.write_text("now a file: every write fails")
    saver = reg.persist_in_background()
    assert saver is not None
    errors: list[str | None] = []
    saver.subscribe(lambda gen, err: errors.append(err))
    assert reg.set("GAIN", 0.2).ok
    reason = await saver.wait()
    assert reason is not None and errors and errors[0] == reason
    assert reg.get("GAIN") == 0.2 and saver.saved_generation == 0
    assert reg.stop_background(2.0)
