"""The page's test helpers: the running pieces, `rovalloc web`'s command line and process."""

from __future__ import annotations

import os
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from demo.page import web_command
from demo.stack import LoopbackStack
from tests.e2e.e2e_helpers import drain
from tests.support.procs import MavPeer

__all__ = ["SCREENSHOTS", "WebStack", "start_web", "stop_web", "web_argv"]

# docs/images/web-*.png are made by these tests: with ROVALLOC_WEB_SCREENSHOTS=docs/images the
# screenshots go there (relative to the repository), otherwise into the tests' own folder, so
# that a test run leaves the tree as it found it
_REPO = Path(__file__).resolve().parents[2]
SCREENSHOTS = _REPO / os.environ["ROVALLOC_WEB_SCREENSHOTS"] \
    if os.environ.get("ROVALLOC_WEB_SCREENSHOTS") else None


@dataclass
class WebStack:
    """The running pieces: the stack, the page's URL, a ground-station peer, the browser page."""

    stack: LoopbackStack
    url: str
    web: subprocess.Popen[str]
    gcs: MavPeer
    page: Any
    shots: Path

    def hello(self) -> None:
        """A HEARTBEAT of the ground-station peer (the daemon forgets a peer silent for 10 s)
        and whatever it had queued discarded."""
        self.gcs.send(self.gcs.mav.heartbeat_encode(6, 8, 0, 0, 4))
        drain(self.gcs)

    def view(self, name: str) -> None:
        """Open one of the page's views (its tab)."""
        self.page.click(f"nav button[data-view={name}]")

    def shot(self, name: str, *, full_page: bool = True) -> None:
        """Screenshot of the page as it is, into docs/images/web-<name>.png."""
        folder = SCREENSHOTS or self.shots
        folder.mkdir(parents=True, exist_ok=True)
        self.page.screenshot(path=str(folder / f"web-{name}.png"), full_page=full_page)


def web_argv(config_path: Path, gcs_address: tuple[str, int], status_path: Path,
             autopilot_port: int | None = None, *extra: str) -> list[str]:
    """`rovalloc web` against a daemon's ground-station link, on a port the OS picks."""
    return [*web_command(config_path, gcs_address, status_path,
                         autopilot_port=autopilot_port), *extra]


def start_web(argv: list[str], cwd: Path) -> tuple[subprocess.Popen[str], str]:
    """Start the page's process; (process, its URL) once it prints its address."""
    web = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True, cwd=cwd,
                           env=LoopbackStack._child_env())
    assert web.stdout is not None
    line = web.stdout.readline()
    if "serving" not in line:
        web.kill()
        raise AssertionError(f"rovalloc web did not start: {line!r}")
    return web, line.split()[-1]


def stop_web(web: subprocess.Popen[str]) -> None:
    """SIGTERM, then SIGKILL after 5 s."""
    web.terminate()
    try:
        web.wait(5)
    except subprocess.TimeoutExpired:
        web.kill()
        web.wait()
