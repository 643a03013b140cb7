"""Untrusted input: arbitrary datagrams never raise, a clean frame after noise survives, and signed
frames meet the signing rules (timestamps, replays, new streams) frame by frame."""

from __future__ import annotations

import hashlib
from collections import Counter

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge import (
    EndpointURL,
    MavlinkEndpoint,
    SignatureCheck,
    SignatureVerifier,
    SigningConfig,
    signing_timestamp_now,
)
from tests.mavlink_bridge.bridge_helpers import Inbox, hb

_PEER = ("127.0.0.1", 40000)
_GOOD = hb().pack(mavlink2.MAVLink(None, srcSystem=255, srcComponent=190))
_MAGIC = {0xFD, 0xFE}
KEY = hashlib.sha256(b"fuzz passphrase").digest()
OTHER_KEY = hashlib.sha256(b"another passphrase").digest()


def _endpoint(inbox: Inbox) -> MavlinkEndpoint:
    # the constructor does no I/O; datagrams are fed straight into the receive path
    return MavlinkEndpoint(EndpointURL("udpin", "127.0.0.1", 0), name="fuzz", source_system=1,
                           source_component=191, on_message=inbox)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.binary(max_size=300), max_size=5))
def test_arbitrary_datagrams_never_raise(datagrams: list[bytes]) -> None:
    inbox = Inbox()
    ep = _endpoint(inbox)
    for data in datagrams:
        ep._datagram_received(data, _PEER)
    assert ep.counters.datagrams == len(datagrams)
    assert ep.counters.received == len(inbox.items)
    ep._datagram_received(_GOOD, _PEER)           # the next clean datagram is always delivered
    assert bytes(inbox.items[-1][0].get_msgbuf()) == _GOOD


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=1, max_size=200).filter(lambda b: not _MAGIC & set(b)))
def test_good_frame_after_noise_in_the_same_datagram(noise: bytes) -> None:
    inbox = Inbox()
    ep = _endpoint(inbox)
    ep._datagram_received(noise + _GOOD, _PEER)
    assert ep.counters.bad_frames == 1 and [bytes(m.get_msgbuf()) for m, _, _ in inbox.items] \
        == [_GOOD]


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=300))
def test_verifier_refuses_random_bytes_and_learns_nothing_from_them(frame: bytes) -> None:
    verifier = SignatureVerifier(KEY)
    expected = SignatureCheck.MALFORMED if len(frame) < 25 else SignatureCheck.BAD_SIGNATURE
    assert verifier.check(frame) is expected  # 25: header, CRC and the 13-byte signature block
    assert verifier.latest_timestamp == 0


# Signed frames that do reach the timestamp and replay rules. Each step sends on one of four
# streams (link id, system, component) a frame whose timestamp is `now` plus a whole number of
# seconds and a half (never on the one-minute edge of a new stream, whatever the few ms the
# example takes), signed with our key, with another key, with its signature damaged, or the
# frame of the step before sent again. The outcome of each is judged by `_Model`, the signing
# specification's rules written out on their own.
STREAMS = ((0, 255, 190), (0, 255, 191), (1, 255, 190), (0, 254, 190))
KINDS = ("ours", "ours", "ours", "other_key", "damaged", "again")
_SECOND = 100_000  # signing timestamps count 10 µs
_NEW_STREAM_WINDOW = 60 * _SECOND  # a new stream's first frame may be at most a minute old
steps = st.lists(st.tuples(st.integers(0, len(STREAMS) - 1), st.integers(-150, 150),
                           st.sampled_from(KINDS)), min_size=1, max_size=30)


def _signed(stream: tuple[int, int, int], timestamp: int, key: bytes) -> bytes:
    """pymavlink's own signed encoding of a heartbeat on `stream` at `timestamp`."""
    link_id, system, component = stream
    mav = mavlink2.MAVLink(None, srcSystem=system, srcComponent=component)
    mav.signing.secret_key = key
    mav.signing.link_id = link_id
    mav.signing.timestamp = timestamp
    mav.signing.sign_outgoing = True
    return bytes(hb().pack(mav))


class _Model:
    """The rules: a bad signature changes nothing; a known stream's timestamp must grow; a new
    stream's first timestamp may be at most a minute behind the newest of now and any accepted."""

    def __init__(self, now: int) -> None:
        self.now = now
        self.last: dict[tuple[int, int, int], int] = {}
        self.newest = 0

    def judge(self, stream: tuple[int, int, int], timestamp: int, key_ok: bool) -> SignatureCheck:
        if not key_ok:
            return SignatureCheck.BAD_SIGNATURE
        if stream in self.last:
            if timestamp <= self.last[stream]:
                return SignatureCheck.REPLAY
        elif timestamp + _NEW_STREAM_WINDOW < max(self.newest, self.now):
            return SignatureCheck.STALE_STREAM
        self.last[stream] = timestamp
        self.newest = max(self.newest, timestamp)
        return SignatureCheck.OK


def _frames(plan: list[tuple[int, int, str]], now: int) -> list[tuple[bytes, SignatureCheck]]:
    """Each step's frame and the outcome the rules give it."""
    model = _Model(now)
    out: list[tuple[bytes, SignatureCheck]] = []
    previous: tuple[bytes, tuple[int, int, int], int, bool] | None = None
    for index, offset_s, kind in plan:
        if kind == "again" and previous is not None:
            frame, stream, timestamp, key_ok = previous
        else:
            stream = STREAMS[index]
            timestamp = now + offset_s * _SECOND + _SECOND // 2
            frame = _signed(stream, timestamp, OTHER_KEY if kind == "other_key" else KEY)
            if kind == "damaged":
                frame = frame[:-1] + bytes([frame[-1] ^ 0x01])
            key_ok = kind not in ("other_key", "damaged")
        out.append((frame, model.judge(stream, timestamp, key_ok)))
        previous = (frame, stream, timestamp, key_ok)
    return out


def test_signed_frames_meet_the_timestamp_and_replay_rules() -> None:
    seen: Counter[SignatureCheck] = Counter()

    @settings(max_examples=300, deadline=None)
    @given(steps)
    def check(plan: list[tuple[int, int, str]]) -> None:
        verifier = SignatureVerifier(KEY)
        for frame, expected in _frames(plan, signing_timestamp_now()):
            assert verifier.check(frame) is expected
            seen[expected] += 1

    check()
    # every rule was reached, many times over
    assert all(seen[outcome] >= 50 for outcome in (
        SignatureCheck.OK, SignatureCheck.BAD_SIGNATURE, SignatureCheck.REPLAY,
        SignatureCheck.STALE_STREAM)), seen


@settings(max_examples=100, deadline=None)
@given(steps, st.lists(st.integers(1024, 65535), min_size=1, max_size=4))
def test_an_endpoint_delivers_exactly_the_frames_the_rules_accept(
        plan: list[tuple[int, int, str]], ports: list[int]) -> None:
    inbox = Inbox()
    ep = MavlinkEndpoint(EndpointURL("udpin", "127.0.0.1", 0), name="fuzz", source_system=1,
                         source_component=191, on_message=inbox,
                         signing=SigningConfig(key=KEY, require_signing=True))
    frames = _frames(plan, signing_timestamp_now())
    for i, (frame, _) in enumerate(frames):
        # a replay from another source port is a replay still: one table for the whole link
        ep._datagram_received(frame, ("127.0.0.1", ports[i % len(ports)]))
    ep._datagram_received(_GOOD, _PEER)  # unsigned, while signing is required
    accepted = [frame for frame, outcome in frames if outcome is SignatureCheck.OK]
    assert [bytes(m.get_msgbuf()) for m, _, _ in inbox.items] == accepted
    assert ep.counters.rejected_signature == len(frames) + 1 - len(accepted)
    assert ep.counters.bad_frames == 0
