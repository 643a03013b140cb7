"""Encode and decode one whole MAVLink 2 frame of a fixed-size message without pymavlink's
general machinery: the same bytes and the same message objects, in fewer steps.

pymavlink's ``decode`` and ``pack`` handle every case (MAVLink 1, arrays, strings, signing) on
every call; on the daemon's hot path (MANUAL_CONTROL in, RC_CHANNELS_OVERRIDE out, once per
pilot input) that generality is most of the cost. For a message type whose fields are all
scalars (no arrays, no strings), the field order, the struct and the checksum seed are fixed,
so a frame is one struct call and one CRC each way.

* :class:`FrameEncoder` builds the unsigned frame ``msg.pack(mav)`` would build (trailing zero
  bytes of the payload trimmed, as MAVLink 2 does), from the field values in field order.
* :func:`parse_datagram` gives the frames of one datagram: the usual one, a whole unsigned
  MAVLink 2 frame, through :func:`decode_frame` (half the cost of ``parse_buffer``'s
  byte-wise framing), anything else through the robust ``parse_buffer``.
* :func:`decode_frame` decodes one complete unsigned MAVLink 2 frame into the message object
  ``MAVLink.decode`` returns (fields, header, ``_msgbuf``, ``_payload``, ``_crc``), and falls
  back to ``MAVLink.decode`` for everything else; CRC and length errors raise ``MAVError``
  with pymavlink's own wording.

``ROVALLOC_PYMAVLINK_CODEC=1`` in the environment (read at import) makes both go through
pymavlink's own ``parse_buffer`` and ``pack`` instead: the same frames, for measuring what this
module saves (bench/e2e.py ``--variants pymavlink_codec``).
"""

from __future__ import annotations

import os
import struct
from collections.abc import Callable, Sequence
from operator import itemgetter
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge.errors import BridgeError

__all__ = ["FrameEncoder", "decode_frame", "is_scalar_message", "new_parser", "parse_datagram"]

_HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sys, comp, id
_CRC = struct.Struct("<H")
_MAGIC_V2 = 0xFD
_V2_OVERHEAD = 12  # MAVLink 2 header (10) + checksum (2), unsigned
_MCRF4XX = getattr(mavlink2, "mcrf4xx", None)  # pymavlink's C checksum, when fastcrc is there
PYMAVLINK_CODEC_ENV = "ROVALLOC_PYMAVLINK_CODEC"
_GENERAL = os.environ.get(PYMAVLINK_CODEC_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def _crc16(data: bytes | bytearray) -> int:
    """The MAVLink checksum (CRC-16/MCRF4XX) of `data`."""
    if _MCRF4XX is not None:
        return int(_MCRF4XX(data, 0xFFFF))
    return int(mavlink2.x25crc(data).crc)


def is_scalar_message(msg_class: Any) -> bool:
    """True if every field of the pymavlink message class is one number (no arrays, strings)."""
    return all(n == 1 for n in msg_class.lengths) and not any(
        t.startswith("char") for t in msg_class.fieldtypes
    )


def _picker(indices: Sequence[int]) -> Callable[[Sequence[Any]], tuple[Any, ...]]:
    """A function returning the items at `indices` as a tuple (even for one index)."""
    if len(indices) == 1:
        (only,) = indices
        return lambda values: (values[only],)
    return itemgetter(*indices)


def _wire_order(msg_class: Any) -> list[int]:
    """Field index of each struct position (MAVLink sorts the wire by field size)."""
    orders: list[int] = list(msg_class.orders)
    return [orders.index(position) for position in range(len(orders))]


class FrameEncoder:
    """Unsigned MAVLink 2 frames of one scalar message type, straight from field values."""

    def __init__(self, msg_class: Any) -> None:
        """Raises BridgeError if the type has array or string fields."""
        if not is_scalar_message(msg_class):
            raise BridgeError(f"{msg_class.msgname}: only scalar-field messages have a fast path")
        self.msg_class = msg_class
        self._wire = _picker(_wire_order(msg_class))  # field values -> struct order
        self._pack = msg_class.unpacker.pack
        self._msg_id = msg_class.id
        self._crc_extra = bytes([msg_class.crc_extra])
        self._mav: Any = mavlink2.MAVLink(None) if _GENERAL else None

    def message(self, values: Sequence[Any]) -> Any:
        """The pymavlink message with these field values (for the signed path)."""
        return self.msg_class(*values)

    def frame(self, seq: int, source_system: int, source_component: int,
              values: Sequence[Any]) -> bytes:
        """The frame for field values in field order; struct.error for a value out of range."""
        if self._mav is not None:
            mav = self._mav
            mav.seq, mav.srcSystem, mav.srcComponent = seq, source_system, source_component
            general: bytes = self.msg_class(*values).pack(mav)
            return general
        payload: bytes = self._pack(*self._wire(values))
        # MAVLink 2 trims trailing zero bytes, but keeps at least one
        payload = payload.rstrip(b"\0") or payload[:1]
        msg_id = self._msg_id
        head = _HEADER.pack(_MAGIC_V2, len(payload), 0, 0, seq, source_system, source_component,
                            msg_id & 0xFFFF, msg_id >> 16)
        body = head + payload
        crc = _crc16(body[1:] + self._crc_extra)
        return body + _CRC.pack(crc)


class _Decoder:
    __slots__ = ("crc_extra", "msg_class", "size", "unpack", "wire")

    def __init__(self, msg_class: Any) -> None:
        self.msg_class = msg_class
        self.crc_extra: int = msg_class.crc_extra
        self.size: int = msg_class.unpacker.size
        self.unpack = msg_class.unpacker.unpack
        # field k is struct value orders[k]
        self.wire = _picker(msg_class.orders)


def _build_decoders() -> dict[int, _Decoder]:
    return {msg_id: _Decoder(cls) for msg_id, cls in mavlink2.mavlink_map.items()
            if is_scalar_message(cls)}


_DECODERS = _build_decoders()


def decode_frame(parser: Any, frame: bytearray) -> Any:
    """``parser.decode(frame)`` for one complete MAVLink 2 frame (unsigned fast path).

    Raises:
        mavlink2.MAVError: bad length or checksum, as ``MAVLink.decode`` would.
    """
    if len(frame) < 12 or frame[0] != _MAGIC_V2 or frame[2] != 0 or parser.signing.secret_key:
        return parser.decode(frame)
    _, mlen, _, compat, seq, src_system, src_component, id_low, id_high = _HEADER.unpack_from(
        frame)
    msg_id = id_low | (id_high << 16)
    decoder = _DECODERS.get(msg_id)
    if decoder is None or mlen != len(frame) - 12:
        return parser.decode(frame)  # unknown or string/array types, and its length error
    (crc,) = _CRC.unpack_from(frame, len(frame) - 2)
    crcbuf = frame[1:-2]
    crcbuf.append(decoder.crc_extra)
    expected = _crc16(crcbuf)
    if crc != expected and not mavlink2.MAVLINK_IGNORE_CRC:
        raise mavlink2.MAVError(
            f"invalid MAVLink CRC in msgID {msg_id} 0x{crc:04x} should be 0x{expected:04x}")
    payload = frame[10:-2]
    if mlen < decoder.size:
        payload.extend(bytes(decoder.size - mlen))  # MAVLink 2 trimmed trailing zeros
    t = decoder.unpack(payload[: decoder.size])
    try:
        msg = decoder.msg_class(*decoder.wire(t))
    except Exception as exc:
        raise mavlink2.MAVError(f"Unable to instantiate MAVLink message of type "
                                f"{decoder.msg_class} : {exc}") from exc
    msg._signed = False
    msg._msgbuf = frame
    msg._payload = frame[6:-2]  # sic: what pymavlink keeps
    msg._crc = crc
    msg._header = mavlink2.MAVLink_header(msg_id, 0, compat, mlen, seq, src_system,
                                          src_component)
    return msg


def new_parser() -> Any:
    """A pymavlink parser with robust parsing: garbage yields BAD_DATA, not an exception."""
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    return parser


def parse_datagram(parser: Any, data: bytes) -> list[Any] | None:
    """The messages (BAD_DATA for bad frames) of one datagram, as ``parser.parse_buffer``
    gives them. Robust parsing should not raise; if it does, the parser state is suspect."""
    if (not _GENERAL and len(data) > _V2_OVERHEAD and data[0] == _MAGIC_V2 and not data[2]
            and len(data) == data[1] + _V2_OVERHEAD and not parser.buf_len()):
        frame = bytearray(data)
        try:
            return [decode_frame(parser, frame)]
        except mavlink2.MAVError as exc:
            return [mavlink2.MAVLink_bad_data(frame, exc.message)]  # what robust parsing gives
    msgs: list[Any] | None = parser.parse_buffer(data)
    return msgs
