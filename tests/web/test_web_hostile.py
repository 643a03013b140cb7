"""Bad input at the page leaves the daemon's output untouched.

A real daemon (armed, a pilot at 20 Hz, output at 50 Hz to a recorded autopilot peer) and a real
`rovalloc web`; while 100 event streams that never read are open and malformed, oversized and
out-of-range requests arrive, every one gets a clear answer and the daemon's output neither
stops for longer than it does without them nor changes.
"""

from __future__ import annotations

import json
import socket
import time
import urllib.error
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from tests.support.fake_autopilot import FakeArduSub
from tests.support.harness import OutputRecorder, Pilot
from tests.support.procs import DaemonProcess, MavPeer
from tests.web.web_helpers import start_web, stop_web, web_argv

_PERIOD_S = 1.0 / 50.0
_PAGE = (255, 27)  # the page's MAVLink ids


@dataclass
class _Recorder(OutputRecorder):
    """The outputs, and every sender whose frames reached the autopilot."""

    senders: set[tuple[int, int]] = field(default_factory=set)

    def _run(self) -> None:
        while not self._stop.is_set():
            arrived_s, msgs = self.peer.read_stamped(0.05)  # the kernel's receive time
            for msg in msgs:
                self.senders.add((msg.get_srcSystem(), msg.get_srcComponent()))
                if msg.get_type() == "RC_CHANNELS_OVERRIDE":
                    self.samples.append((arrived_s, tuple(int(getattr(msg, f"chan{c}_raw"))
                                                          for c in range(1, 7))))


def _request(url: str, body: bytes | None = None,
             headers: dict[str, str] | None = None) -> tuple[int, dict[str, Any]]:
    request = urllib.request.Request(url, data=body, method="POST" if body is not None else "GET",
                                     headers=headers or {"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(request, timeout=10) as reply:
            return reply.status, json.loads(reply.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read() or b"{}")


def _raw(host: str, port: int, data: bytes) -> bytes:
    with socket.create_connection((host, port), timeout=10) as sock:
        sock.sendall(data)
        out = b""
        while chunk := sock.recv(65536):
            out += chunk
        return out


def test_bad_input_gets_an_answer_and_no_output_gap(
        start: Callable[..., DaemonProcess], autopilot: FakeArduSub) -> None:
    daemon = start({"arming": {"start_armed": True}, "output": {"rate_hz": 50}})
    web, url = start_web(web_argv(daemon.config_path, daemon.gcs_address, daemon.status_path),
                         daemon.config_path.parent)
    host, port = url.removeprefix("http://").rstrip("/").split(":")
    gcs = MavPeer(system=255, component=190, remote=daemon.gcs_address)
    streams: list[socket.socket] = []
    try:
        with _Recorder(autopilot) as outputs, Pilot(gcs) as pilot:
            pilot.x = 400
            deadline = time.monotonic() + 10
            while _request(url + "api/live")[1].get("connected") is not True:
                assert time.monotonic() < deadline, "the page never heard the daemon"
                time.sleep(0.1)
            t0 = time.monotonic()
            time.sleep(2.0)  # the baseline
            t1 = time.monotonic()
            # 100 browsers opening the live view, none of which ever reads
            for _ in range(100):
                sock = socket.create_connection((host, int(port)), timeout=5)
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
                sock.sendall(b"GET /api/live/stream HTTP/1.1\r\nHost: x\r\n\r\n")
                streams.append(sock)
            answers = [
                _request(url + "api/params", b"{not json"),
                _request(url + "api/params", b'{"name": "PILOT_EXPO", "value": 7}'),
                _request(url + "api/params", b'{"name": "PILOT_EXPO", "value": "x"}'),
                _request(url + "api/motor-test", b'{"thruster": 1, "percent": 50}'),
                _request(url + "api/motor-test",
                         b'{"thruster": 1, "percent": 50, "duration_s": 1, "confirm": true}'),
                _request(url + "api/nothing"),
                # what another site's page can make a browser send without a CORS preflight
                _request(url + "api/motor-test", b'{"thruster": 1, "percent": 50, "confirm": true}',
                         {"Content-Type": "text/plain"}),
            ]
            garbage = _raw(host, int(port), b"\x00\xff garbage\r\n\r\n")
            huge = _raw(host, int(port), b"GET / HTTP/1.1\r\nX: " + b"a" * 20000 + b"\r\n\r\n")
            time.sleep(2.0)  # the streams sit unread meanwhile
            t2 = time.monotonic()
            busy = _raw(host, int(port), b"GET /api/live/stream HTTP/1.1\r\n\r\n")
        # with an access token, and the actions turned off
        token_file = daemon.config_path.parent / "web-token"
        token_file.write_text("s3cret-token\n")
        locked, locked_url = start_web(
            web_argv(daemon.config_path, daemon.gcs_address, daemon.status_path,
                     None, "--token-file", str(token_file), "--no-motor-test"),
            daemon.config_path.parent)
        try:
            no_token = _request(locked_url + "api/info")
            wrong = _request(locked_url + "api/info?token=guess")
            right = _request(locked_url + "api/info?token=s3cret-token")
            test_off = _request(locked_url + "api/motor-test?token=s3cret-token",
                                b'{"thruster": 1, "percent": 5, "confirm": true}')
        finally:
            stop_web(locked)
    finally:
        for sock in streams:
            sock.close()
        gcs.close()
        stop_web(web)
    assert no_token[0] == wrong[0] == 401 and "token" in no_token[1]["error"]
    assert right[0] == 200 and right[1]["actions"]["motor_test"] is False
    assert test_off[0] == 403 and "turned off" in test_off[1]["error"]
    # nothing of the page reached the autopilot (no HEARTBEAT from 255 hiding the pilot's
    # absence from its GCS failsafe): everything it sends stops at the daemon
    assert _PAGE not in outputs.senders and (1, 191) in outputs.senders, outputs.senders
    statuses = [status for status, _ in answers]
    assert statuses == [400, 422, 422, 400, 409, 404, 415], answers
    assert "JSON body" in answers[6][1]["error"]
    assert "out of range [0, 1], got 7" in answers[1][1]["error"]
    assert "confirm" in answers[3][1]["error"]
    assert "armed" in answers[4][1]["text"]
    assert garbage.startswith(b"HTTP/1.1 400") and b"not an HTTP" in garbage
    assert huge.startswith(b"HTTP/1.1 431")
    assert busy.startswith(b"HTTP/1.1 503") and b"too many" in busy
    baseline_gap_s = outputs.max_gap_s(t0, t1)
    attack_gap_s = outputs.max_gap_s(t1, t2)
    pwms = {pwm for _, pwm in outputs.between(t0 + 0.5, t2)}
    assert len(pwms) == 1, pwms  # the pilot's command throughout: nothing else went out
    # the recorder dates frames by the kernel's receive stamps (OutputRecorder), so neither
    # window borrows frames this busy process read late; the page's load must add no gap of
    # one output period to the baseline's
    assert attack_gap_s < baseline_gap_s + _PERIOD_S, (baseline_gap_s, attack_gap_s)
    baseline_hz, attack_hz = outputs.rate_hz(t0, t1), outputs.rate_hz(t1, t2)
    assert attack_hz >= 0.95 * baseline_hz, (baseline_hz, attack_hz)
    print(f"output: longest gap {baseline_gap_s * 1000:.1f} ms before, "
          f"{attack_gap_s * 1000:.1f} ms under bad input; {baseline_hz:.1f} Hz before, "
          f"{attack_hz:.1f} Hz under it (period {_PERIOD_S * 1000:.0f} ms)")
