"""The frames a link sends: our ids, our sequence number, our signing state.

One reused pymavlink ``MAVLink`` encoder per link. A frame is built from a message object
(:meth:`OutgoingFrames.pack`) or, on the hot path, from a message type's field values
(:meth:`OutgoingFrames.fields`, `mavlink_bridge.fast_codec.FrameEncoder`); either may name
another sender (``*_as``: a message relayed on another's behalf keeps its sender's ids and our
own sequence is not advanced). With signing, the signing timestamp keeps pace with the clock
(a receiver accepts a new stream only if it is at most a minute old) and every frame goes
through pymavlink's signer.

Every method raises what the encoder raises on a value the message cannot carry; the endpoint
counts and logs it (`mavlink_bridge.endpoint`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge.fast_codec import FrameEncoder
from mavlink_bridge.signing import SigningConfig, signing_timestamp_now

__all__ = ["OutgoingFrames"]


class OutgoingFrames:
    """Frame building for one link: ids, sequence and (optional) signing."""

    def __init__(self, source_system: int, source_component: int,
                 signing: SigningConfig | None) -> None:
        self._mav = mavlink2.MAVLink(None, srcSystem=source_system,
                                     srcComponent=source_component)
        self.signed = signing is not None and signing.sign_outgoing
        """True when every frame is signed (then the field-value path builds a message)."""
        if signing is not None and signing.sign_outgoing:
            self._mav.signing.secret_key = signing.key
            self._mav.signing.link_id = signing.link_id
            self._mav.signing.sign_outgoing = True
            self._mav.signing.timestamp = signing_timestamp_now()

    def _keep_timestamp_fresh(self) -> None:
        if self.signed:
            now = signing_timestamp_now()
            if now > self._mav.signing.timestamp:
                self._mav.signing.timestamp = now

    def pack(self, msg: Any) -> bytes:
        """``msg`` (a pymavlink message) as our frame; advances our sequence."""
        mav = self._mav
        self._keep_timestamp_fresh()
        frame: bytes = msg.pack(mav)
        mav.seq = (mav.seq + 1) & 0xFF
        return frame

    def pack_as(self, msg: Any, source_system: int, source_component: int,
                seq: int | None) -> bytes:
        """``msg`` as a frame of another sender, sequence ``seq`` (None: ours, not advanced)."""
        mav = self._mav
        saved = (mav.srcSystem, mav.srcComponent, mav.seq)
        self._keep_timestamp_fresh()
        try:
            mav.srcSystem, mav.srcComponent = source_system, source_component
            mav.seq = saved[2] if seq is None else seq & 0xFF
            frame: bytes = msg.pack(mav)
        finally:
            mav.srcSystem, mav.srcComponent, mav.seq = saved
        return frame

    def fields(self, encoder: FrameEncoder, values: Sequence[Any]) -> bytes:
        """The frame of ``encoder``'s type from its field values, as :meth:`pack` would build
        it from the message; advances our sequence."""
        if self.signed:
            return self.pack(encoder.message(values))
        mav = self._mav
        frame = encoder.frame(mav.seq, mav.srcSystem, mav.srcComponent, values)
        mav.seq = (mav.seq + 1) & 0xFF
        return frame

    def fields_as(self, encoder: FrameEncoder, values: Sequence[Any], source_system: int,
                  source_component: int, seq: int | None) -> bytes:
        """:meth:`fields` with another sender's ids (see :meth:`pack_as`)."""
        seq = self._mav.seq if seq is None else seq
        if self.signed:
            return self.pack_as(encoder.message(values), source_system, source_component, seq)
        return encoder.frame(seq, source_system, source_component, values)
