"""ArduSub SITL as a test peer: boot it with our script, drive it, read its outputs back.

`booted_sitl(work)` starts the binary named by ``ARDUSUB_SITL`` (skipping, with the reason, when
there is none) in `work`, with ``SCR_ENABLE=1`` and ``service/autopilot/rovalloc.lua`` in
``work/scripts``, ArduPilot's ``sub.parm`` defaults (``ARDUSUB_SITL_DEFAULTS``, or
``Tools/autotest/default_params/sub.parm`` of the checkout the binary was built in) and the
vectored frame. SERIAL0 dials our pymavlink peer (`Sitl.peer`, the ground station, system 255)
and SERIAL1 dials `Sitl.daemon_port`, where a daemon under test listens (``udpin``). Everything
is on 127.0.0.1.

`Sitl.run()` sends frames and sticks at 50 Hz while it samples outputs 1-6 from
SERVO_OUTPUT_RAW (200 Hz); `Sitl.frame()` builds an RC_CHANNELS_OVERRIDE as the daemon (1/191)
or as any other sender.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.support.procs import REPO_ROOT, MavPeer

SCRIPT = REPO_ROOT / "service" / "autopilot" / "rovalloc.lua"
NEUTRAL = (1500,) * 6
HOLD_S = 0.2  # RVA_HOLD_MS default
# What a sample can add to the script's hold: SERVO_OUTPUT_RAW every 5 ms, the script's 5 ms
# loop, ArduSub's output loop, and a loaded 2-core machine's scheduling.
SAMPLE_SLACK_S = 0.06
SERVO_OUTPUT_RAW = 36
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
SUB_MODE_MANUAL = 19
FORCE_ARM = 21196  # ArduPilot's magic param2: arm without pre-arm checks (no GPS in a tank)

Sample = tuple[float, tuple[int, ...]]


def sitl_paths() -> tuple[Path, Path]:
    """The SITL binary and its defaults file, or a skip that says what is missing."""
    named = os.environ.get("ARDUSUB_SITL")
    if not named:
        pytest.skip("ARDUSUB_SITL is not set: no ArduSub SITL binary to run the script against")
    binary = Path(named).expanduser()
    if not (binary.is_file() and os.access(binary, os.X_OK)):
        pytest.skip(f"ARDUSUB_SITL={named} is not an executable file")
    defaults_named = os.environ.get("ARDUSUB_SITL_DEFAULTS")
    # build/sitl/bin/ardusub inside an ArduPilot checkout
    defaults = (Path(defaults_named).expanduser() if defaults_named
                else binary.resolve().parents[3] / "Tools/autotest/default_params/sub.parm")
    if not defaults.is_file():
        pytest.skip(f"no ArduSub defaults file at {defaults} (set ARDUSUB_SITL_DEFAULTS)")
    if not SCRIPT.is_file():
        pytest.skip(f"{SCRIPT.relative_to(REPO_ROOT)} is not in this checkout")
    return binary, defaults


class Sitl:
    """A running ArduSub SITL and the ground-station peer it dials (udpclient)."""

    def __init__(self, proc: subprocess.Popen[bytes], peer: MavPeer, log_path: Path,
                 daemon_port: int) -> None:
        self.proc = proc
        self.peer = peer
        self.daemon_port = daemon_port
        self.log_path = log_path
        self.texts: list[tuple[float, str]] = []
        self.named: dict[str, float] = {}
        self._next_heartbeat = 0.0
        self._daemon = mavlink2.MAVLink(None, srcSystem=1, srcComponent=191)

    # --- receiving ---------------------------------------------------------------------------

    def read(self, timeout_s: float) -> list[Any]:
        """What arrives within `timeout_s`; keeps our heartbeat going and records texts."""
        now = time.monotonic()
        if now >= self._next_heartbeat and self.peer.last_sender is not None:
            self._next_heartbeat = now + 1.0
            self.peer.send(self.peer.mav.heartbeat_encode(6, 8, 0, 0, 4))
        msgs = self.peer._read(timeout_s)
        for msg in msgs:
            kind = msg.get_type()
            if kind == "STATUSTEXT":
                self.texts.append((time.monotonic(), msg.text))
            elif kind == "NAMED_VALUE_FLOAT":
                self.named[msg.name] = msg.value
        return msgs

    def wait_for(self, kind: str, predicate: Callable[[Any], bool], timeout_s: float) -> Any:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for msg in self.read(0.05):
                if msg.get_type() == kind and predicate(msg):
                    return msg
            assert self.proc.poll() is None, f"SITL exited\n{self.console()}"
        raise AssertionError(f"no {kind} within {timeout_s} s\n{self.console()[-3000:]}")

    def console(self) -> str:
        return self.log_path.read_text(errors="replace")

    def texts_since(self, t0: float) -> list[str]:
        return [text for t, text in self.texts if t >= t0]

    # --- sending -----------------------------------------------------------------------------

    def frame(self, pwm: dict[int, int], *, sysid: int = 1, compid: int = 191,
              target: tuple[int, int] = (1, 1)) -> bytes:
        """An RC_CHANNELS_OVERRIDE whose chanN_raw is `pwm[N]` (0 elsewhere), as `sysid/compid`."""
        mav = (self._daemon if (sysid, compid) == (1, 191)
               else mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid))
        chans = [pwm.get(n, 0) for n in range(1, 19)]
        data: bytes = mav.rc_channels_override_encode(*target, *chans).pack(mav)
        mav.seq = (mav.seq + 1) % 256
        return data

    def command(self, command: int, *params: float) -> int:
        """COMMAND_LONG to the autopilot; its COMMAND_ACK result."""
        args = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        self.peer.send(self.peer.mav.command_long_encode(1, 1, command, 0, *args))
        ack = self.wait_for("COMMAND_ACK", lambda m: m.command == command, 5.0)
        return int(ack.result)

    def param(self, name: str, value: float | None = None) -> float:
        """Set `name` when `value` is given; its value as ArduSub reports it."""
        if value is None:
            self.peer.send(self.peer.mav.param_request_read_encode(1, 1, name.encode(), -1))
        else:
            self.peer.send(self.peer.mav.param_set_encode(1, 1, name.encode(), value, 9))
        msg = self.wait_for("PARAM_VALUE", lambda m: m.param_id == name, 5.0)
        return float(msg.param_value)

    def run(self, duration_s: float, frames: Callable[[], list[bytes]] | None = None,
            sticks: tuple[int, int, int, int] | None = None,
            until: Callable[[tuple[int, ...]], bool] | None = None,
            each: Callable[[], object] | None = None) -> tuple[list[Sample], float]:
        """For `duration_s` (or until a sample satisfies `until`): send `frames()` and the
        ground station's `sticks` (x, y, z, r as MANUAL_CONTROL) and call `each()` (a pilot
        of a daemon, say) at 50 Hz; collect outputs 1-6.

        Returns the samples and the time the last frame went out (0.0 if none did).
        """
        samples: list[Sample] = []
        last_frame = 0.0
        next_send = time.monotonic()
        deadline = next_send + duration_s
        while (now := time.monotonic()) < deadline:
            if now >= next_send:
                next_send += 0.02
                for data in frames() if frames is not None else []:
                    self.peer.send_bytes(data)
                    last_frame = time.monotonic()
                if sticks is not None:
                    self.peer.send(self.peer.mav.manual_control_encode(1, *sticks, 0))
                if each is not None:
                    each()
            for msg in self.read(max(0.0, min(next_send, deadline) - time.monotonic())):
                if msg.get_type() == "SERVO_OUTPUT_RAW" and msg.port == 0:
                    outputs = tuple(getattr(msg, f"servo{n}_raw") for n in range(1, 7))
                    samples.append((time.monotonic(), outputs))
                    if until is not None and until(outputs):
                        return samples, last_frame
        return samples, last_frame

    def drive(self, pwm: dict[int, int], duration_s: float = 0.5, **kw: Any) -> list[Sample]:
        """Our daemon's frames with `pwm` for `duration_s`; the samples."""
        return self.run(duration_s, lambda: [self.frame(pwm)], **kw)[0]


def outputs_of(samples: list[Sample], after_s: float = 0.0) -> set[tuple[int, ...]]:
    """The distinct outputs seen at least `after_s` after the first sample."""
    if not samples:
        return set()
    t0 = samples[0][0]
    return {out for t, out in samples if t - t0 >= after_s}


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


@contextmanager
def booted_sitl(work: Path, *, model: str = "vectored", defaults_name: str = "sub.parm",
                install_script: bool = True, params: str = "",
                home: str | None = None) -> Iterator[Sitl]:
    """ArduSub SITL running our script in `work`, SERVO_OUTPUT_RAW at 200 Hz; stopped after.

    `model` is SITL's ``--model`` and `defaults_name` the defaults file beside
    ``ARDUSUB_SITL_DEFAULTS`` (``sub-6dof.parm`` for ``vectored_6dof``: with ``sub.parm`` the
    autopilot would stay on the vectored frame). Without `install_script` the script is neither
    copied nor enabled, nor waited for: whoever uses the SITL installs it (``setup-autopilot``).
    `params` (``NAME VALUE`` lines) are added to the defaults. `home` is SITL's ``--home``
    (``lat,lon,alt_m,heading_deg``); without it SITL starts at its default location.
    """
    binary, defaults = sitl_paths()
    if defaults_name != defaults.name:
        defaults = defaults.with_name(defaults_name)
        if not defaults.is_file():
            pytest.skip(f"no ArduSub defaults file at {defaults}")
    (work / "scripts").mkdir()
    if install_script:
        shutil.copy(SCRIPT, work / "scripts" / SCRIPT.name)
    ours = work / "scripting.parm"
    # SIM_RC_FAIL 1: no RC receiver, as on a BlueROV2 (SITL would otherwise feed one, whose
    # input ArduSub counts as the pilot's and whose 1500 µs replace an expired override).
    ours.write_text(("SCR_ENABLE 1\n" if install_script else "") + "SIM_RC_FAIL 1\n" + params)
    peer = MavPeer(system=255, component=190)
    daemon_port = _free_udp_port()
    log_path = work / "sitl.log"
    argv = [str(binary), "--model", model, "--defaults", f"{defaults},{ours}", "-I0",
            "--serial0", f"udpclient:127.0.0.1:{peer.port}",
            "--serial1", f"udpclient:127.0.0.1:{daemon_port}", "--serial2", "none",
            *(["--home", home] if home is not None else [])]
    with log_path.open("wb") as log:
        proc = subprocess.Popen(argv, cwd=work, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL)
    sitl = Sitl(proc, peer, log_path, daemon_port)
    try:
        sitl.wait_for("HEARTBEAT", lambda m: m.get_srcSystem() == 1, 60.0)
        if install_script:
            sitl.wait_for("STATUSTEXT",
                          lambda m: "rovalloc.lua" in m.text and "running" in m.text, 60.0)
        assert sitl.command(MAV_CMD_SET_MESSAGE_INTERVAL, SERVO_OUTPUT_RAW, 5000) == 0
        yield sitl
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        peer.close()
