"""The wheel, installed into a fresh venv, runs from any directory: `--version` and a short demo.

The wheel is built from a copy of the tracked sources (so the test leaves no `build/` behind in
the tree) and installed with `--no-deps`; the venv reaches the locked dependencies through a
path file naming this interpreter's site-packages (no network, nothing resolved again). That
directory holds an editable install of the project, but a path named in a `.pth` file is not
scanned for `.pth` files itself, so the editable finder never loads: the test checks that the
packages, the shipped files and the version come from the venv's own copy.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

from service import __version__

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def _run(argv: list[str], cwd: Path, env: dict[str, str], timeout: float) -> str:
    proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"{argv}: exit {proc.returncode}\n{out[-3000:]}"
    return proc.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("needs the git checkout to copy the tracked sources from")
    root = tmp_path_factory.mktemp("wheel")
    src = root / "src"
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others",
                            "--exclude-standard"], cwd=REPO, capture_output=True,
                           check=True).stdout.decode().split("\0")
    for name in filter(None, files):
        if (REPO / name).is_file() and not name.startswith("tests/"):
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, src / name)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    _run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(root / "dist"),
          str(src)], root, env, 300)
    (wheel,) = (root / "dist").glob("rov_thrust_allocator-*.whl")
    target = root / "venv"
    venv.create(target, with_pip=False)
    python = target / "bin" / "python"
    purelib = Path(_run([str(python), "-c",
                         "import sysconfig; print(sysconfig.get_path('purelib'))"],
                        root, env, 60).strip())
    (purelib / "locked-deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet",
          "--no-deps", "--no-index", str(wheel)], root, env, 300)
    env["PATH"] = f"{target / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    return target, env


def test_the_installed_command_reports_its_version(
        installed: tuple[Path, dict[str, str]], tmp_path: Path) -> None:
    target, env = installed
    out = _run([str(target / "bin" / "rovalloc"), "--version"], tmp_path, env, 60)
    assert out.strip() == f"rovalloc {__version__}"
    where = _run([str(target / "bin" / "python"), "-c",
                  "import service, demo, allocator, simulator, mavlink_bridge\n"
                  "from service.data import shipped_file\n"
                  "for m in (service, demo, allocator, simulator, mavlink_bridge):"
                  " print(m.__file__)\n"
                  "print(shipped_file('bluerov2.yaml'))"], tmp_path, env, 60)
    for line in where.splitlines():
        assert Path(line).is_relative_to(target), line


def test_a_short_demo_runs_from_an_empty_directory(
        installed: tuple[Path, dict[str, str]], tmp_path: Path) -> None:
    target, env = installed
    out = _run([str(target / "bin" / "rovalloc"), "demo", "--duration-scale", "0.05",
                "--out", "demo.png", "--web", "127.0.0.1:0"], tmp_path, env, 120)
    assert "thrusters neutral" in out
    assert (tmp_path / "demo.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "demo-run" / "daemon.yaml").is_file()
