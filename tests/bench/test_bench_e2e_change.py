"""bench/e2e_change.py: the stick schedule, the decoding of a command, and latency per change
against relays whose answers are known (prompt, paced and coalescing, lossy)."""

from __future__ import annotations

import random
from itertools import pairwise

from pymavlink.dialects.v20 import common as mavlink2

from bench.e2e_change import (
    CLASSIFY_US,
    DWELL_S,
    POSITIONS,
    Schedule,
    change_latencies,
    classify,
    schedule,
    thruster_pwms,
)


def test_schedule_dwells_120_to_220_ms_and_never_goes_back() -> None:
    for rate_hz in (50.0, 400.0, 1000.0):
        plan = schedule(round(rate_hz * 20), rate_hz, random.Random(7))
        dwell_s = [(b - a) / rate_hz for a, b in pairwise(plan.changes)]
        period_s = 1.0 / rate_hz
        assert len(dwell_s) >= 80  # 20 s at about 170 ms
        assert min(dwell_s) >= DWELL_S[0] - 1e-9
        assert max(dwell_s) <= DWELL_S[1] + period_s + 1e-9
        positions = [plan.position[c] for c in plan.changes]
        assert all(p != q for p, q in pairwise(positions))  # each change moves
        assert all(p != r for p, r in zip(positions, positions[2:], strict=False))  # nor back
        for a, b in pairwise([*plan.changes, len(plan.position)]):
            assert len(set(plan.position[a:b])) == 1


def test_thruster_pwms_reads_channels_9_to_14_of_a_trimmed_payload() -> None:
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=191)
    pwms = [1100, 1900, 1500, 1234, 1765, 1501]
    msg = mavlink2.MAVLink_rc_channels_override_message(1, 1, *[65535] * 8, *pwms, 0, 0, 0, 0)
    frame = msg.pack(mav)
    payload = frame[10 : 10 + frame[1]]
    assert len(payload) < 38  # the trailing zero channels are trimmed on the wire
    assert thruster_pwms(payload) == tuple(pwms)


def test_classify_takes_the_position_within_the_tolerance_or_none() -> None:
    table = [(1600, 1400, 1500), (1400, 1600, 1500)]
    assert classify((1600 + CLASSIFY_US, 1400, 1500), table) == 0
    assert classify((1401, 1599, 1500), table) == 1
    assert classify((1500, 1500, 1500), table) is None  # neutral carries no position
    assert classify((1600 + CLASSIFY_US + 1, 1400, 1500), table) is None


def _plan(rate_hz: float = 1000.0, seconds: float = 10.0) -> tuple[Schedule, list[int]]:
    plan = schedule(round(rate_hz * seconds), rate_hz, random.Random(3))
    period_ns = round(1e9 / rate_hz)
    return plan, [i * period_ns for i in range(len(plan.position))]


def test_a_prompt_relay_measures_its_own_delay() -> None:
    plan, send_ns = _plan()
    outputs = [(t + 300_000, p) for t, p in zip(send_ns, plan.position, strict=True)]
    lat, missed, at_ns = change_latencies(plan, send_ns, outputs, 0, len(send_ns))
    assert missed == 0 and len(lat) == len(plan.changes)
    assert at_ns == [send_ns[c] for c in plan.changes]
    assert all(abs(x - 300.0) < 1e-6 for x in lat)


def test_a_paced_coalescing_relay_is_measured_by_the_wait_for_its_slot() -> None:
    # A relay that sends only at 75 Hz slots, each carrying the newest input: matching an answer
    # to an input (as a phase table would) gives half an input period; the pilot waits the slot.
    plan, send_ns = _plan()
    slot_ns = round(1e9 / 75.0)
    outputs = []
    i = 0
    for t in range(0, send_ns[-1], slot_ns):
        while i + 1 < len(send_ns) and send_ns[i + 1] <= t:
            i += 1
        outputs.append((t + 100_000, plan.position[i]))
    lat, missed, _ = change_latencies(plan, send_ns, outputs, 0, len(send_ns))
    assert missed == 0
    expected = []
    for c in plan.changes:
        first_slot = -(-send_ns[c] // slot_ns) * slot_ns
        expected.append((first_slot + 100_000 - send_ns[c]) / 1000.0)
    assert lat == expected
    assert max(lat) > 10_000  # up to a whole slot: what a pilot meets


def test_late_old_commands_are_ignored_and_unanswered_changes_are_missed() -> None:
    plan, send_ns = _plan(rate_hz=50.0, seconds=4.0)
    a, b = plan.changes[1], plan.changes[2]
    outputs = [(send_ns[a] + 1_000, plan.position[a - 1]),  # the old position, still in flight
               (send_ns[a] + 2_000, None),  # neutral
               (send_ns[a] + 5_000, plan.position[a])]  # only then the new one
    lat, missed, at_ns = change_latencies(plan, send_ns, outputs, a, b + 1)
    assert lat == [5.0] and at_ns == [send_ns[a]]
    assert missed == 1  # change b: no command ever carried it
    assert len(POSITIONS) >= 3  # a change never goes back to the position before
