"""rovalloc.lua applies the daemon's commands in the daemon's order: by the frame's MAVLink
sequence number, which ArduPilot hands the script in the message (mavlink_message_t's seq).

A link between the companion and the autopilot that reorders or duplicates (a serial radio, a
second route through a router) must not take the outputs back to an older command.
"""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from tests.autopilot.ardupilot_standin import VM_INSTRUCTION_LIMIT, StandIn
from tests.autopilot.mavlink_frames import rc_override

LOOP_MS = 5
TAKEOVER_MS = 180


def _pwm(level: int) -> dict[int, int]:
    return {n: 1200 + 10 * level for n in range(1, 7)}


def test_an_older_frame_after_a_newer_one_is_dropped_and_counted() -> None:
    ap = StandIn().load()
    assert ap.push(rc_override(_pwm(5), seq=10))
    ap.advance(LOOP_MS)
    assert ap.push(rc_override(_pwm(4), seq=9))  # overtaken on the way
    ap.advance(LOOP_MS)
    assert ap.last_pwm() == _pwm(5)
    assert ap.push(rc_override(_pwm(5), seq=10))  # a copy
    assert ap.push(rc_override(_pwm(6), seq=11))
    ap.advance(LOOP_MS)
    assert ap.last_pwm() == _pwm(6)
    ap.advance(1000)
    assert ap.named_last("RVA_OLD") == 2.0
    assert ap.named_last("RVA_RX") == 2.0


def test_in_one_run_the_newest_by_sequence_wins_across_the_wrap() -> None:
    ap = StandIn().load()
    assert ap.push(rc_override(_pwm(1), seq=250))
    ap.advance(LOOP_MS)
    for level, seq in ((4, 3), (2, 254), (3, 1)):  # arrival order is not the daemon's
        assert ap.push(rc_override(_pwm(level), seq=seq))
    ap.advance(LOOP_MS)
    assert ap.last_pwm() == _pwm(4)


def test_after_the_commands_lapse_a_restarted_daemon_is_taken_at_once() -> None:
    ap = StandIn().load()
    assert ap.push(rc_override(_pwm(5), seq=200))
    ap.advance(LOOP_MS)
    ap.advance(TAKEOVER_MS + 20)  # lapsed: neutral
    assert ap.texts_with("lapsed")
    assert ap.push(rc_override(_pwm(8), seq=150))  # "behind" 200, but the commands lapsed
    ap.advance(LOOP_MS)
    assert ap.last_pwm() == _pwm(8)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 255),
       st.lists(st.tuples(st.integers(0, 3), st.booleans()), min_size=5, max_size=60))
def test_reordered_and_duplicated_frames_never_go_back(start: int,
                                                       link: list[tuple[int, bool]]) -> None:
    """Each frame i (sequence start + i) is held back 0-3 runs, maybe copied; the outputs only
    ever move to a later frame's command."""
    ap = StandIn().load()
    pending: list[tuple[int, int]] = []  # (due run, frame)
    applied: list[int] = []
    for run, (hold, copy) in enumerate(link):
        pending.append((run + hold, run))
        if copy:
            pending.append((run + hold + 1, run))
        for _, frame in sorted(p for p in pending if p[0] <= run):
            assert ap.push(rc_override(_pwm(frame % 60), seq=(start + frame) % 256))
        pending = [p for p in pending if p[0] > run]
        ap.advance(LOOP_MS)
        level = (ap.last_pwm().get(1, 1200) - 1200) // 10
        if ap.writes_since(ap.clock_ms - LOOP_MS):
            applied.append(level)
    assert applied == sorted(applied)
    assert ap.max_instructions < VM_INSTRUCTION_LIMIT // 2
