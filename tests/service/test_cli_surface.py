"""`rovalloc`'s command line as a user meets it: order, help text, file kinds, pipes."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from service.cli.check import detect_kind
from service.cli.main import build_parser, main
from service.data import SHIPPED_FILES, shipped_file

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config"
_MODULE = re.compile(r"(?<![/\w])(service|simulator|demo|allocator|mavlink_bridge)\.[a-z_]{2,}")
ORDER = ["run", "setup-autopilot", "check-config", "allocate", "envelope", "sim", "demo",
         "param-metadata", "web"]


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_subcommands_are_listed_in_order_of_use() -> None:
    assert list(_subparsers(build_parser())) == ORDER


@pytest.mark.parametrize("command", ORDER)
def test_every_option_has_help_and_no_internal_names(command: str) -> None:
    sub = _subparsers(build_parser())[command]
    missing = [a.dest for a in sub._actions if not a.help]
    assert missing == []
    text = sub.format_help()
    assert "``" not in text and "Raises:" not in text  # no raw docstring
    assert _MODULE.search(text) is None, f"{command} --help shows a module name"


def test_options_mean_one_file_kind_each() -> None:
    subs = _subparsers(build_parser())
    meaning = {"--config": "daemon", "--vehicle": "vehicle", "--sim-config": "sim"}
    for command, sub in subs.items():
        for action in sub._actions:
            for option in action.option_strings:
                if option in meaning:
                    assert action.help is not None
                    words = {"daemon": "daemon", "vehicle": "vehicle", "sim": "simulator"}
                    assert words[meaning[option]] in action.help.lower(), (command, option)


def test_shipped_files_agree_with_the_config_templates() -> None:
    for name in SHIPPED_FILES:
        assert shipped_file(name).read_bytes() == (CONFIG / name).read_bytes(), name


@pytest.mark.parametrize(("name", "kind"), [("bluerov2.yaml", "vehicle"),
                                            ("daemon.yaml", "daemon"),
                                            ("sim_bluerov2.yaml", "sim")])
def test_check_config_reads_the_kind_from_the_file(
        name: str, kind: str, capsys: pytest.CaptureFixture[str]) -> None:
    path = CONFIG / name
    assert detect_kind(yaml.safe_load(path.read_text())) == kind
    assert main(["check-config", str(path)]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith(f"{path}: ") and "OK" in first


def test_check_config_of_a_bad_daemon_config_names_the_key(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    raw = yaml.safe_load((CONFIG / "daemon.yaml").read_text())
    raw["vehicle"] = str(CONFIG / "bluerov2.yaml")
    raw["output"]["rate_hz"] = -3
    bad = tmp_path / "daemon.yaml"
    bad.write_text(yaml.safe_dump(raw))
    assert main(["check-config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "output.rate_hz" in err and str(bad) in err
    # read as what it is not, it fails too (no silent success)
    assert main(["check-config", "--kind", "vehicle", str(CONFIG / "daemon.yaml")]) == 2


@pytest.mark.parametrize(("feed", "argv"), [
    ("", ["--help"]),
    # far more than a pipe buffer holds, so the writer meets the closed pipe
    ("yes '1 0 0 0 0 0' | head -5000 | ", ["allocate", "--vehicle", str(CONFIG / "bluerov2.yaml")]),
])
def test_piped_into_head_no_traceback(feed: str, argv: list[str]) -> None:
    cmd = " ".join(f"'{a}'" for a in [sys.executable, "-m", "service.cli.main", *argv])
    proc = subprocess.run(["sh", "-c", f"{feed}{cmd} | head -1"],
                          capture_output=True, text=True, timeout=60, cwd=REPO)
    assert proc.returncode == 0
    assert proc.stdout.count("\n") == 1
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr, proc.stderr
