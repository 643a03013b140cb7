"""The pilot's commands in the sender's order (`service.pilot.ordering`): the rule, its resets,
and properties under any impairment of the link (`tests.support.impairment`, simulated time).
"""

from __future__ import annotations

from dataclasses import dataclass

from hypothesis import given, settings
from hypothesis import strategies as st

from service.pilot.ordering import MAX_SENDERS, FrameOrder
from tests.support.impairment import Fades, ImpairedPath, Impairment

PILOT = (255, 190)
TIMEOUT_S = 1.0


def test_newer_within_half_the_circle_older_beyond_and_the_wrap() -> None:
    order = FrameOrder(TIMEOUT_S)
    assert order.admit(PILOT, 250, 0.0)
    assert order.admit(PILOT, 3, 0.01)  # 250 → 3 is 9 ahead across the wrap
    assert not order.admit(PILOT, 252, 0.02)  # 7 behind
    assert not order.admit(PILOT, 3, 0.03)  # a copy
    assert order.admit(PILOT, 3 + 127, 0.04)  # the farthest still ahead
    assert not order.admit(PILOT, (3 + 127 + 128) % 256, 0.05)  # 128 ahead reads as behind
    assert order.counters.as_dict() == {"older": 2, "duplicate": 1, "resets": 0,
                                        "evicted_senders": 0}


def test_each_sender_has_its_own_stream() -> None:
    order = FrameOrder(TIMEOUT_S)
    assert order.admit(PILOT, 100, 0.0)
    assert order.admit((254, 190), 50, 0.01)
    assert order.admit((255, 191), 50, 0.02)
    assert not order.admit(PILOT, 99, 0.03)


def test_a_restarted_sender_is_taken_once_its_silence_passes_the_timeout() -> None:
    order = FrameOrder(TIMEOUT_S)
    assert order.admit(PILOT, 200, 0.0)
    # restarted within the timeout, its counter now at 150: 50 behind the frame applied
    assert not order.admit(PILOT, 150, 0.5)
    assert not order.admit(PILOT, 151, 0.99)
    assert order.admit(PILOT, 152, 1.01)  # more than the timeout since 200 was applied
    assert order.counters.resets == 1
    assert not order.admit(PILOT, 151, 1.02)  # the new stream is ordered as any


def test_the_timeout_change_moves_the_reset() -> None:
    order = FrameOrder(TIMEOUT_S)
    assert order.admit(PILOT, 10, 0.0)
    order.gap_s = 3.0
    assert not order.admit(PILOT, 9, 2.0)
    assert order.admit(PILOT, 9, 3.5)


def test_streams_are_bounded_and_the_stalest_goes() -> None:
    order = FrameOrder(TIMEOUT_S)
    assert order.admit(PILOT, 10, 0.0)
    for i in range(MAX_SENDERS):
        assert order.admit((255, i + 1), 0, 0.1 + i * 0.01)
    assert order.counters.evicted_senders == 1
    assert order.admit(PILOT, 9, 0.5)  # its stream was evicted: taken as it comes


def test_report_says_what_was_dropped_at_most_every_ten_seconds() -> None:
    order = FrameOrder(TIMEOUT_S)
    assert order.report(0.0) is None
    order.admit(PILOT, 10, 0.0)
    order.admit(PILOT, 9, 0.01)
    order.admit(PILOT, 9, 0.02)
    text = order.report(0.1)
    assert text is not None and "2 older and 0 duplicate" in text
    order.admit(PILOT, 10, 0.2)
    assert order.report(5.0) is None
    text = order.report(10.2)
    assert text is not None and "0 older and 1 duplicate" in text and "totals 2, 1" in text


# ------------------------------------------------------------------ properties, simulated time


@dataclass(frozen=True)
class Flight:
    """A pilot's stream (send times, sequence numbers) through an impaired link."""

    sent_s: list[float]
    seqs: list[int]
    arrivals: list[tuple[float, int]]  # (time, index into sent_s), in arrival order
    delay_max_s: float


@st.composite
def flights(draw: st.DrawFn) -> Flight:
    n = draw(st.integers(20, 300))
    period_s = 0.02
    delay_max_s = draw(st.floats(0.0, 0.9 * TIMEOUT_S))
    fade_every_s = draw(st.floats(0.5, 5.0))
    fades = draw(st.none() | st.builds(Fades, st.just(fade_every_s),
                                       st.floats(0.0, min(0.9 * TIMEOUT_S, fade_every_s * 0.9)),
                                       st.floats(0.0, 2.0)))
    impairment = Impairment(loss=draw(st.floats(0.0, 0.5)), duplicate=draw(st.floats(0.0, 0.5)),
                            delay_min_s=0.0, delay_max_s=delay_max_s, fades=fades)
    path = ImpairedPath(impairment, draw(st.integers(0, 2**32)))
    # 1 or 2 per frame: the pilot's other messages share its counter (< 127 per timeout)
    steps = draw(st.lists(st.integers(1, 2), min_size=n, max_size=n))
    # pauses: a silence, and after a long enough one a restarted counter anywhere
    pauses = draw(st.dictionaries(st.integers(1, n - 1), st.floats(0.0, 3.0), max_size=3))
    t, seq = 0.0, draw(st.integers(0, 255))
    sent_s: list[float] = []
    seqs: list[int] = []
    arrivals: list[tuple[float, int]] = []
    for i in range(n):
        pause_s = pauses.get(i, 0.0)
        t += period_s + pause_s
        if pause_s > TIMEOUT_S + delay_max_s and draw(st.booleans()):
            seq = draw(st.integers(0, 255))
        else:
            seq = (seq + steps[i]) % 256
        sent_s.append(t)
        seqs.append(seq)
        arrivals.extend((at, i) for at in path.deliveries(t))
    arrivals.sort()
    return Flight(sent_s, seqs, arrivals, delay_max_s)


@settings(max_examples=300, deadline=None)
@given(flights())
def test_under_any_impairment_only_the_newest_frame_so_far_is_applied(flight: Flight) -> None:
    order = FrameOrder(TIMEOUT_S)
    applied: list[tuple[float, int]] = []
    newest = -1
    for at, i in flight.arrivals:
        is_newest = i > newest
        newest = max(newest, i)
        admitted = order.admit(PILOT, flight.seqs[i], at)
        # exactly the frames newer than everything that arrived before: no older frame's
        # command after a newer one, and no live frame dropped (so a fade the link rides out
        # is ridden out by the filter too: it adds no gap)
        assert admitted == is_newest, (at, i, flight.seqs[i])
        if admitted:
            applied.append((at, i))
    indices = [i for _, i in applied]
    assert indices == sorted(set(indices))
    if applied:
        # the failsafe runs from the last applied frame: at most the link's delay after the
        # last frame the pilot sent that arrived, and nothing later revives thrust
        last_at, last_i = applied[-1]
        assert last_at <= flight.sent_s[-1] + flight.delay_max_s + 1e-9
        assert all(i <= last_i for at, i in flight.arrivals if at > last_at)
