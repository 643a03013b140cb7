"""The fast codec gives exactly what pymavlink gives: the same frames, messages and errors."""

from __future__ import annotations

import struct
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge import BridgeError, FrameEncoder, SigningConfig, decode_frame
from mavlink_bridge.fast_codec import is_scalar_message

_SCALAR = sorted((c for c in mavlink2.mavlink_map.values() if is_scalar_message(c)),
                 key=lambda c: c.id)
_RANGES = {"uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 65535),
           "int16_t": (-32768, 32767), "uint32_t": (0, 2**32 - 1),
           "int32_t": (-(2**31), 2**31 - 1), "uint64_t": (0, 2**64 - 1),
           "int64_t": (-(2**63), 2**63 - 1)}


def _field(ftype: str) -> st.SearchStrategy[Any]:
    if ftype in ("float", "double"):
        width = 32 if ftype == "float" else 64
        return st.floats(allow_nan=False, width=width)
    low, high = _RANGES[ftype]
    # zeros are common on the wire and exercise MAVLink 2's trailing-zero trimming
    return st.one_of(st.just(0), st.integers(low, high))


@st.composite
def _message(draw: st.DrawFn) -> tuple[Any, list[Any]]:
    cls = draw(st.sampled_from(_SCALAR))
    return cls, [draw(_field(t)) for t in cls.fieldtypes]


def _key(msg: Any) -> tuple[Any, ...]:
    h = msg.get_header()
    return (type(msg).__name__, str(msg), bytes(msg.get_msgbuf()), bytes(msg._payload or b""),
            msg._crc, msg._signed, (h.msgId, h.incompat_flags, h.compat_flags, h.mlen, h.seq,
                                    h.srcSystem, h.srcComponent))


def _decoded(frame: bytes, fast: bool) -> tuple[Any, ...]:
    parser = mavlink2.MAVLink(None)
    try:
        msg = decode_frame(parser, bytearray(frame)) if fast else parser.decode(bytearray(frame))
    except mavlink2.MAVError as exc:
        return ("error", str(exc))
    return ("ok", *_key(msg))


@settings(max_examples=400, deadline=None)
@given(_message(), st.integers(0, 255))
def test_encoder_frames_equal_pymavlink_pack(message: tuple[Any, list[Any]], seq: int) -> None:
    cls, values = message
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=191)
    mav.seq = seq
    assert FrameEncoder(cls).frame(seq, 1, 191, values) == cls(*values).pack(mav)


@settings(max_examples=400, deadline=None)
@given(_message(), st.lists(st.tuples(st.integers(0, 400), st.integers(0, 255)), max_size=2),
       st.integers(0, 60))
def test_decode_equals_pymavlink_even_when_corrupted(
    message: tuple[Any, list[Any]], flips: list[tuple[int, int]], cut: int
) -> None:
    cls, values = message
    frame = bytearray(cls(*values).pack(mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)))
    for position, value in flips:
        frame[position % len(frame)] = value
    if cut:
        frame = frame[: max(1, len(frame) - cut)]
    assert _decoded(bytes(frame), fast=True) == _decoded(bytes(frame), fast=False)


def test_decode_of_a_clean_frame_is_the_message() -> None:
    mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    frame = mav.manual_control_encode(1, 300, -20, 500, 200, 7).pack(mav)
    msg = decode_frame(mavlink2.MAVLink(None), bytearray(frame))
    assert (msg.get_type(), msg.x, msg.y, msg.z, msg.r, msg.buttons) == (
        "MANUAL_CONTROL", 300, -20, 500, 200, 7)
    assert msg.get_srcSystem() == 255 and bytes(msg.get_msgbuf()) == frame


def test_encoder_refuses_arrays_and_bad_values() -> None:
    with pytest.raises(BridgeError):
        FrameEncoder(mavlink2.MAVLink_statustext_message)
    encoder = FrameEncoder(mavlink2.MAVLink_rc_channels_override_message)
    with pytest.raises(struct.error):
        encoder.frame(0, 1, 191, [1, 1, *[70000] * 18])


_RC = mavlink2.MAVLink_rc_channels_override_message
_RC_VALUES = [1, 1, *[65535] * 8, 1500, 1400, 1600, 1500, 1700, 1300, 0, 0, 0, 0]


async def test_endpoint_send_fields_is_send_of_the_message(open_endpoint: Any,
                                                            new_peer: Any) -> None:
    autopilot = new_peer()
    host, port = autopilot.address
    ep = await open_endpoint(f"udpout:{host}:{port}")
    ep.send_fields(FrameEncoder(_RC), _RC_VALUES)
    ep.send(_RC(*_RC_VALUES))
    first, second = await autopilot.recv(), await autopilot.recv()
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=191)
    assert first == _RC(*_RC_VALUES).pack(mav)  # seq 0
    assert second[4] == 1 and ep.counters.sent == 2
    ep.send_fields(FrameEncoder(_RC), [1, 1, *[-5] * 18])  # cannot be carried: counted, no raise
    assert ep.counters.send_errors == 1


async def test_endpoint_send_fields_signs_when_signing(open_endpoint: Any,
                                                       new_peer: Any) -> None:
    key = bytes(range(32))
    autopilot = new_peer()
    host, port = autopilot.address
    ep = await open_endpoint(f"udpout:{host}:{port}", signing=SigningConfig(key=key))
    autopilot.parser.signing.secret_key = key  # pymavlink's own verifier as the judge
    ep.send_fields(FrameEncoder(_RC), _RC_VALUES)
    msg = await autopilot.recv_msg()
    assert msg.get_type() == "RC_CHANNELS_OVERRIDE" and msg._signed
    assert (msg.chan9_raw, msg.chan14_raw) == (1500, 1300)
