"""The vehicle's page beside the demo: `rovalloc web` against the demo's daemon.

`VehiclePage(stack, host, port).start()` starts ``python -m service.cli.main web`` as its own
process (its own session, like the stack's children) with the daemon's ground-station link,
status file and config, and the simulator as the autopilot of the set-up view; its stdout and
log go to ``web.log`` in the stack's work folder, where `wait_url()` reads the address the page
prints once it listens. The page is a ground station of the daemon: `stop()` ends it (SIGTERM)
before the daemon is stopped. It is an extra: a taken port or a page that does not come up is
reported and the demo carries on without it (`docs/web.md`).
"""

from __future__ import annotations

import asyncio
import errno
import re
import signal
import socket
import subprocess
import sys
from pathlib import Path

from demo.stack import LoopbackStack, child_env, end_process

__all__ = ["DEFAULT_WEB_HOST", "DEFAULT_WEB_PORT", "VehiclePage", "listen_refusal", "web_command"]

# `rovalloc web`'s own default (docs/web.md); 0 lets the OS choose
DEFAULT_WEB_HOST = "127.0.0.1"
DEFAULT_WEB_PORT = 8080
_SERVING = re.compile(r"rovalloc web: serving (http://\S+)")
_STOP_TIMEOUT_S = 5.0


def web_command(config_path: Path, gcs_address: tuple[str, int], status_path: Path,
                listen: str = "127.0.0.1:0", autopilot_port: int | None = None,
                log_level: str = "WARNING") -> list[str]:
    """`rovalloc web`'s command line against a daemon's ground-station link (`listen`:
    HOST:PORT, port 0 = the OS chooses; `autopilot_port`: the set-up view's autopilot on
    127.0.0.1)."""
    host, port = gcs_address
    argv = [sys.executable, "-m", "service.cli.main", "web", "--config", str(config_path),
            "--daemon", f"udpout:{host}:{port}", "--listen", listen,
            "--status-file", str(status_path), "--log-level", log_level]
    if autopilot_port is not None:
        argv += ["--autopilot", f"udpout:127.0.0.1:{autopilot_port}"]
    return argv


def listen_refusal(host: str, port: int) -> str | None:
    """Why a TCP server cannot listen on `host:port` now (bound as asyncio's server binds),
    or None."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                return f"port {host}:{port} is taken"
            return f"cannot listen on {host}:{port}: {exc.strerror or exc}"
    return None


class VehiclePage:
    """The page's process for one demo run: `start()`, `await wait_url()`, `stop()`."""

    def __init__(self, stack: LoopbackStack, host: str = DEFAULT_WEB_HOST,
                 port: int = DEFAULT_WEB_PORT) -> None:
        self.stack = stack
        self.host = host
        self.port = port
        self.log_path = stack.work_dir / "web.log"
        self.proc: subprocess.Popen[bytes] | None = None
        self.url: str | None = None
        self.exit_status: int | None = None

    def argv(self) -> list[str]:
        """The page's command line for the running stack."""
        return web_command(self.stack.daemon_config_path, self.stack.gcs_address,
                           self.stack.status_path, f"{self.host}:{self.port}",
                           self.stack.sim_port)

    def start(self) -> str | None:
        """Start the page's process; None, or why it was not started."""
        if (refused := listen_refusal(self.host, self.port)) is not None:
            return refused
        self.log_path.unlink(missing_ok=True)
        with self.log_path.open("ab") as log:  # the child keeps its own descriptor
            self.proc = subprocess.Popen(
                self.argv(), stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                cwd=self.stack.work_dir, start_new_session=True,
                env=child_env())
        return None

    def _served_url(self) -> str | None:
        try:
            found = _SERVING.search(self.log_path.read_text(errors="replace"))
        except OSError:
            return None
        return found.group(1) if found else None

    async def wait_url(self, timeout_s: float = 10.0) -> str | None:
        """The page's address once it listens; None when it exited or was slower than
        `timeout_s` (it is then stopped)."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while self.proc is not None and loop.time() < deadline:
            if (url := self._served_url()) is not None:
                self.url = url
                return url
            if self.proc.poll() is not None:
                break
            await asyncio.sleep(0.05)
        await asyncio.to_thread(self.stop)
        return None

    def failure(self) -> str:
        """Why the page is not there, from its exit status and the last line of its log."""
        tail = LoopbackStack.log_tail(self.log_path, 1).strip()
        status = "did not start in time" if self.exit_status is None or self.exit_status < 0 \
            else f"exited with status {self.exit_status}"
        return f"rovalloc web {status}" + (f": {tail}" if tail else "")

    def stop(self, timeout_s: float = _STOP_TIMEOUT_S) -> int | None:
        """SIGTERM the page (SIGKILL after `timeout_s`); its exit status. Idempotent."""
        self.exit_status = end_process(self.proc, signal.SIGTERM, timeout_s)
        return self.exit_status
