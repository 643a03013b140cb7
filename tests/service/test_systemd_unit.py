"""The shipped unit file: required settings present, and `systemd-analyze verify` accepts it."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
UNIT = REPO / "systemd" / "rov-thrust-allocator.service"


def settings() -> dict[str, str]:
    out: dict[str, str] = {}
    for line in UNIT.read_text().splitlines():
        if "=" in line and not line.startswith("#"):
            key, _, value = line.partition("=")
            out[key.strip()] = value.strip()
    return out


def test_unit_has_required_settings() -> None:
    s = settings()
    assert s["Type"] == "notify"
    assert re.fullmatch(r"\d+s?", s["WatchdogSec"])
    assert s["Restart"] == "on-failure"
    assert s["User"] not in ("root", "0", "")
    assert s["NoNewPrivileges"] == "yes"
    assert s["ProtectSystem"] == "strict"
    assert "/var/lib/rov-thrust-allocator" in s["ReadWritePaths"]
    assert "--param-file /var/lib/rov-thrust-allocator/" in s["ExecStart"]
    assert " run --config " in s["ExecStart"]


def test_unit_gives_cpu_precedence_without_real_time() -> None:
    s = settings()
    assert int(s["CPUWeight"]) >= 500  # a default unit has 100 (docs/robustness.md)
    assert -10 <= int(s["Nice"]) < 0
    assert int(s["IOWeight"]) > 100
    assert s["RestrictRealtime"] == "yes"
    assert s.get("CPUSchedulingPolicy", "other") in ("other", "batch")
    assert "LimitRTPRIO" not in s and "CAP_SYS_NICE" not in s.get("AmbientCapabilities", "")


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze absent")
def test_systemd_analyze_verify(tmp_path: Path) -> None:
    rovalloc = Path(sys.executable).parent / "rovalloc"
    assert rovalloc.exists()
    text = UNIT.read_text()
    exec_path = settings()["ExecStart"].split()[0]
    copy = tmp_path / UNIT.name
    copy.write_text(text.replace(exec_path, str(rovalloc)))
    proc = subprocess.run(["systemd-analyze", "verify", str(copy)], capture_output=True,
                          text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    assert UNIT.name not in proc.stderr, proc.stderr
