"""RC_CHANNELS_OVERRIDE frames as rovalloc.lua receives them: pymavlink's wire encoding, laid out
as the C struct mavlink_message_t that ArduPilot's mavlink:receive_chan() hands a script."""

from __future__ import annotations

import itertools
import struct

from pymavlink.dialects.v10 import common as mavlink1
from pymavlink.dialects.v20 import common as mavlink2

PAYLOAD_ROOM = 264  # payload64[(255 + 2 + 7) / 8] in mavlink_message_t
STRUCT_SIZE = 291
# What lies in the struct past a frame's payload; not zero, so that a script reading past `len`
# would see nonsense.
FILLER = 0xA5
# One link's sequence counter, as the daemon's: every frame built here is one up on the last.
_SEQ = itertools.count()


def rc_override(
    pwm: dict[int, int],
    *,
    sysid: int = 1,
    compid: int = 191,
    target_system: int = 1,
    target_component: int = 1,
    chan17: int = 0,
    chan18: int = 0,
    mavlink_version: int = 2,
    seq: int | None = None,
) -> bytes:
    """RC_CHANNELS_OVERRIDE on the wire, `pwm` = {output N (1..16): µs}, other outputs 0;
    sequence number `seq` (None: the next of the module's counter)."""
    chans = [pwm.get(n, 0) for n in range(1, 17)] + [chan17, chan18]
    seq = next(_SEQ) % 256 if seq is None else seq
    if mavlink_version == 1:
        mav1 = mavlink1.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        mav1.seq = seq
        msg1 = mavlink1.MAVLink_rc_channels_override_message(
            target_system, target_component, *chans[:8])
        return bytes(msg1.pack(mav1))
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.seq = seq
    msg = mavlink2.MAVLink_rc_channels_override_message(target_system, target_component, *chans)
    return bytes(msg.pack(mav))


def message_struct(wire: bytes, filler: int = FILLER) -> bytes:
    """The bytes of ArduPilot's mavlink_message_t for one parsed frame.

    Layout: checksum (uint16), magic, len, incompat_flags, compat_flags, seq, sysid, compid,
    msgid (24 bits), payload64[33], ck[2], signature[13]: 291 bytes, packed, little-endian.
    """
    magic = wire[0]
    if magic == 0xFD:
        length, incompat, compat, seq, sysid, compid = wire[1:7]
        msgid = int.from_bytes(wire[7:10], "little")
        payload = wire[10:10 + length]
    elif magic == 0xFE:
        length, seq, sysid, compid, msgid = wire[1:6]
        incompat = compat = 0
        payload = wire[6:6 + length]
    else:
        raise ValueError(f"not a MAVLink frame: magic {magic:#x}")
    ck = wire[len(wire) - 2:]
    checksum = int.from_bytes(ck, "little")
    head = struct.pack("<HBBBBBBB", checksum, magic, length, incompat, compat, seq, sysid, compid)
    room = payload + bytes([filler]) * (PAYLOAD_ROOM - len(payload))
    out = head + msgid.to_bytes(3, "little") + room + ck + bytes(13)
    assert len(out) == STRUCT_SIZE
    return out
