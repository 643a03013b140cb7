"""Fuzzing the real daemon over loopback while the real pilot holds a neutral stick.

Classes: 10,000 random datagrams; 10,000 mutated valid frames (bit flips, truncation, wrong
length byte, wrong CRC_EXTRA, spliced headers); MANUAL_CONTROL with every field at its
extremes; PARAM_SET with NaN, inf, huge values and unknown ids; COMMAND_LONG with unknown
commands. For each class: the daemon keeps running and keeps its output rate, nothing it
rejects moves a thruster, arms, disarms or tunes, and the class is counted.

The daemon is armed and the pilot's neutral stick keeps the failsafe off, so the allocator is
live during every class: an accepted forward-stick frame would show at once as thrust.
"""

from __future__ import annotations

import itertools
import json
import random
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from allocator import Vehicle
from tests.support.harness import (
    NEUTRAL_PWM,
    OutputRecorder,
    Pilot,
    mutated_frames,
    random_datagrams,
    send_paced,
    udp_drops,
)
from tests.support.procs import DaemonProcess, MavPeer, expected_allocation, manual_control

# the daemon's output rate in real time, beside floods: measured with no other test beside it
pytestmark = pytest.mark.alone

RATE_HZ = 50.0
FUZZ_RATE_HZ = 4000.0
FUZZ_COUNT = 10_000
CONFIG: dict[str, Any] = {"arming": {"start_armed": True}, "output": {"rate_hz": RATE_HZ}}
TUNED = {"SCALE_Y": 0.75}


@dataclass
class Session:
    daemon: DaemonProcess
    pilot: Pilot
    out: OutputRecorder
    gcs: MavPeer
    attacker: socket.socket
    params: Path


@contextmanager
def fuzz_session(start: Any, autopilot: MavPeer, tmp_path: Path) -> Iterator[Session]:
    params = tmp_path / "params.json"
    params.write_text(json.dumps(TUNED))
    daemon = start({**CONFIG, "parameters": {"file": str(params)}})
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    # the pilot's sticks and the test's frames come from one ground station (255/190): one
    # socket and one sequence counter, as a real one has (the daemon orders its frames by it)
    with (
        MavPeer(system=255, component=190, remote=daemon.gcs_address) as gcs,
        OutputRecorder(autopilot) as out,
        Pilot(gcs) as pilot,
    ):
        daemon.wait_status(lambda s: not s["failsafe"])
        try:
            yield Session(daemon, pilot, out, gcs, attacker, params)
        finally:
            attacker.close()


def _fresh_status(daemon: DaemonProcess) -> dict[str, Any]:
    """A status written after now (the file is rewritten every second)."""
    now = time.time()
    return daemon.wait_status(lambda s: s["time_unix"] > now + 0.05, timeout_s=5.0)


def _blast(session: Session, datagrams: list[bytes]) -> tuple[dict[str, Any], dict[str, Any], int]:
    """Send `datagrams` from the attacker; return (status before, after, datagrams delivered)."""
    port = session.daemon.gcs_address[1]
    before = _fresh_status(session.daemon)
    drops0 = udp_drops(port)
    t0 = time.monotonic()
    sent = send_paced(session.attacker, session.daemon.gcs_address, datagrams, FUZZ_RATE_HZ)
    time.sleep(0.2)
    t1 = time.monotonic()
    after = _fresh_status(session.daemon)
    delivered = sent - (udp_drops(port) - drops0)
    _check_alive_and_rate(session, t0, t1)
    return before, after, delivered


def _check_alive_and_rate(session: Session, t0: float, t1: float) -> None:
    assert session.daemon.proc.poll() is None, session.daemon.log_text()
    rate = session.out.rate_hz(t0, t1)
    gap = session.out.max_gap_s(t0, t1)
    print(f"output {rate:.1f} Hz, longest gap {gap * 1000:.0f} ms over {t1 - t0:.1f} s")
    # generous bounds for a loaded 2-core machine; bench-style figures are in docs/robustness.md
    assert rate > 0.7 * RATE_HZ
    assert gap < 0.5


def _delta(before: dict[str, Any], after: dict[str, Any], group: str, key: str) -> int:
    if group == "gcs":
        return int(after["links"]["gcs"][key] - before["links"]["gcs"][key])
    return int(after[group][key] - before[group][key])


def _assert_rejected_and_neutral(session: Session, before: Any, after: Any, delivered: int) -> None:
    # every valid frame on the GCS link is the pilot's MANUAL_CONTROL: nothing hostile got in
    received = _delta(before, after, "gcs", "received")
    assert received == _delta(before, after, "daemon", "manual_control")
    # every delivered datagram was counted as at least one bad frame
    assert _delta(before, after, "gcs", "bad_frames") >= delivered > 0.9 * FUZZ_COUNT
    assert _delta(before, after, "gcs", "handler_errors") == 0
    assert all(pwm == NEUTRAL_PWM for _, pwm in session.out.samples)
    assert after["armed"] is True
    assert session.params.read_text() == json.dumps(TUNED)


def _valid_frames() -> list[bytes]:
    mav = MavPeer(system=255, component=190)
    try:
        m = mav.mav
        msgs = [
            m.manual_control_encode(1, 1000, 1000, 1000, 1000, 0xFFFF),
            m.param_set_encode(1, 191, b"SCALE_X", 0.0, 9),
            m.command_long_encode(1, 191, 400, 0, 0, 0, 0, 0, 0, 0, 0),
            m.heartbeat_encode(6, 8, 0, 0, 4),
            m.param_request_list_encode(1, 191),
        ]
        return [msg.pack(m) for msg in msgs]
    finally:
        mav.close()


def test_random_datagrams(start: Any, autopilot: MavPeer, tmp_path: Path) -> None:
    datagrams = random_datagrams(random.Random(20_101), FUZZ_COUNT)
    with fuzz_session(start, autopilot, tmp_path) as session:
        before, after, delivered = _blast(session, datagrams)
        _assert_rejected_and_neutral(session, before, after, delivered)
        print(f"random: {len(datagrams)} sent, {delivered} delivered")


def test_mutated_frames(start: Any, autopilot: MavPeer, tmp_path: Path) -> None:
    frames = mutated_frames(random.Random(20_102), _valid_frames(), FUZZ_COUNT)
    with fuzz_session(start, autopilot, tmp_path) as session:
        before, after, delivered = _blast(session, frames)
        _assert_rejected_and_neutral(session, before, after, delivered)
        print(f"mutated: {len(frames)} sent, {delivered} delivered")


EXTREMES_I16 = (-32768, -1001, -1000, 0, 1000, 1001, 32767)
EXTREMES_U16 = (0, 1, 0x7FFF, 0xFFFF)
EXTREMES_U8 = (0, 1, 3, 0x80, 0xFF)


def test_manual_control_extremes(
    start: Any, autopilot: MavPeer, tmp_path: Path, vehicle: Vehicle
) -> None:
    rng = random.Random(20_103)
    with fuzz_session(start, autopilot, tmp_path) as session:
        gcs = session.gcs
        before = _fresh_status(session.daemon)
        t0 = time.monotonic()
        sent = 0
        for x, y, z, r in itertools.product(EXTREMES_I16, repeat=4):  # 2401 frames
            target = 1 if sent % 10 else rng.choice((0, 2, 255))
            aux = [rng.choice(EXTREMES_I16) for _ in range(6)]
            gcs.send(
                gcs.mav.manual_control_encode(
                    target, x, y, z, r,
                    rng.choice(EXTREMES_U16), rng.choice(EXTREMES_U16), rng.choice(EXTREMES_U8),
                    rng.choice(EXTREMES_I16), rng.choice(EXTREMES_I16), *aux,
                )
            )  # fmt: skip
            sent += 1
            if sent % 50 == 0:
                time.sleep(0.02)
        time.sleep(0.3)
        t1 = time.monotonic()
        after = _fresh_status(session.daemon)
        _check_alive_and_rate(session, t0, t1)
        # accepted input, clamped: every command stayed inside the PWM range
        window = session.out.between(t0, t1)
        assert any(pwm != NEUTRAL_PWM for _, pwm in window)
        assert all(1100 <= p <= 1900 for _, pwm in window for p in pwm)
        assert _delta(before, after, "pilot", "clamped") > sent
        assert _delta(before, after, "daemon", "manual_wrong_target") > 0.9 * sent / 10
        assert _delta(before, after, "daemon", "allocation_errors") == 0
        # the extreme values mean what the spec says: beyond full stick is full stick,
        # INT16_MAX is "axis absent"
        session.pilot.x = 0
        for frame, tau in (
            ((-32768, -32768, -32768, -32768), [-100.0, -75.0, 80.0, 0, 0, -15.0]),
            ((32767, 32767, 32767, 32767), [0, 0, 0, 0, 0, 0]),
            ((1001, -1001, 1001, 1001), [100.0, -75.0, -80.0, 0, 0, 15.0]),
        ):
            want = tuple(int(p) for p in expected_allocation(vehicle, tau).pwm_us)
            mark = time.monotonic()
            manual_control(gcs, *frame)
            deadline = mark + 3.0
            while time.monotonic() < deadline and not any(
                pwm == want for _, pwm in session.out.between(mark, time.monotonic())
            ):
                time.sleep(0.01)
            assert any(pwm == want for _, pwm in session.out.between(mark, time.monotonic()))


BAD_VALUES = (float("nan"), float("inf"), float("-inf"), 3.4e38, -3.4e38, 1e20, -1e20)


def _param_snapshot(gcs: MavPeer) -> dict[str, float]:
    gcs.drain()
    gcs.send(gcs.mav.param_request_list_encode(1, 191))
    values = gcs.collect(1.5, "PARAM_VALUE")
    assert values
    return {m.param_id: float(m.param_value) for m in values}


def test_param_set_hostile_values(start: Any, autopilot: MavPeer, tmp_path: Path) -> None:
    rng = random.Random(20_104)
    with fuzz_session(start, autopilot, tmp_path) as session:
        gcs = session.gcs
        snapshot = _param_snapshot(gcs)
        assert snapshot["SCALE_Y"] == 0.75 and len(snapshot) > 20
        names: list[bytes] = [n.encode() for n in snapshot]
        names += [rng.randbytes(rng.randint(1, 16)) for _ in range(100)]  # unknown ids, any bytes
        names += [b"", b"SCALE_XX", b"scale_x", b"\x00SCALE_X", b"A" * 16, b"THR7_ENABLE"]
        frames = []
        for name in names:
            for value in BAD_VALUES:
                frames.append(gcs.mav.param_set_encode(1, 191, name, value, rng.randrange(256)))
        frames += [  # unknown ids with plausible values
            gcs.mav.param_set_encode(1, rng.choice((0, 191)), rng.randbytes(16), 1.0, 9)
            for _ in range(200)
        ]
        before = _fresh_status(session.daemon)
        t0 = time.monotonic()
        for i, msg in enumerate(frames):
            gcs.send(msg)
            if i % 20 == 19:
                time.sleep(0.02)  # each refusal is answered: let the answers drain
        time.sleep(0.3)
        t1 = time.monotonic()
        after = _fresh_status(session.daemon)
        _check_alive_and_rate(session, t0, t1)
        refused = _delta(before, after, "params", "sets_refused")
        print(f"param_set: {len(frames)} sent, {refused} refused")
        assert refused == len(frames)
        assert _delta(before, after, "params", "sets_accepted") == 0
        assert session.params.read_text() == json.dumps(TUNED)
        assert _param_snapshot(gcs) == snapshot
        assert all(pwm == NEUTRAL_PWM for _, pwm in session.out.samples)


@pytest.mark.parametrize("target_component", [191])
def test_command_long_unknown(
    start: Any, autopilot: MavPeer, tmp_path: Path, target_component: int
) -> None:
    rng = random.Random(20_105)
    known = {400}  # MAV_CMD_COMPONENT_ARM_DISARM, the one command we act on
    with fuzz_session(start, autopilot, tmp_path) as session:
        gcs = session.gcs
        commands = [c for c in rng.sample(range(65536), 1100) if c not in known][:1000]
        before = _fresh_status(session.daemon)
        t0 = time.monotonic()
        for i, command in enumerate(commands):
            params = [rng.choice((*BAD_VALUES, 0.0, 1.0)) for _ in range(7)]
            gcs.send(
                gcs.mav.command_long_encode(
                    1, target_component, command, rng.randrange(256), *params
                )
            )
            if i % 20 == 19:
                time.sleep(0.02)
        time.sleep(0.3)
        t1 = time.monotonic()
        after = _fresh_status(session.daemon)
        _check_alive_and_rate(session, t0, t1)
        assert _delta(before, after, "daemon", "unsupported_commands") == len(commands)
        assert _delta(before, after, "daemon", "arm_commands") == 0
        acks = gcs.collect(0.3, "COMMAND_ACK")  # the tail of the answers
        assert acks and all(a.result == 3 for a in acks)  # MAV_RESULT_UNSUPPORTED
        assert after["armed"] is True
        assert all(pwm == NEUTRAL_PWM for _, pwm in session.out.samples)
