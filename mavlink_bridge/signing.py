"""MAVLink 2 message signing: key loading, configuration and incoming-frame verification.

Signature = first 6 bytes of SHA-256(key + frame up to and including the timestamp); the
timestamp counts 10 µs since 2015-01-01 00:00:00 UTC and must increase per stream
(link id, system, component) — MAVLink "Message Signing" specification.

Incoming frames are verified here rather than by pymavlink's ``MAVLink.check_signature``
because that one (pymavlink 2.4.49) records a stream's timestamp *before* comparing the
signature — one forged frame with a far-future timestamp then locks the real sender out —
and keeps its replay table per parser, so a replay from a fresh source port (a fresh parser)
would be accepted as a new stream.
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import os
import stat
import time
from collections import OrderedDict
from dataclasses import dataclass

from mavlink_bridge.errors import BridgeError, SigningKeyError

__all__ = [
    "SignatureCheck",
    "SignatureVerifier",
    "SigningConfig",
    "load_signing_key",
    "signing_timestamp_now",
]

KEY_LEN = 32
_SIGNATURE_BLOCK_LEN = 13     # link id (1) + timestamp (6) + signature (6)
_EPOCH_2015_S = 1420070400    # 2015-01-01T00:00:00Z, the MAVLink signing epoch
_NEW_STREAM_WINDOW = 6_000_000  # 60 s in 10 µs units: how old a new stream's first frame may be
_MAX_STREAMS = 256            # only correctly signed frames add streams; bound it anyway


def signing_timestamp_now() -> int:
    """The current wall-clock time as a MAVLink signing timestamp (10 µs since 2015)."""
    return max(0, int((time.time() - _EPOCH_2015_S) * 100_000))


@dataclass(frozen=True)
class SigningConfig:
    """MAVLink 2 signing for one link.

    Attributes:
        key: the 32-byte secret key.
        link_id: our link id in outgoing signatures (0..255).
        sign_outgoing: sign every frame we encode (forwarded frames pass unchanged).
        require_signing: drop (and count) unsigned frames; badly signed and replayed frames are
            dropped whenever a key is configured.
    """

    key: bytes
    link_id: int = 0
    sign_outgoing: bool = True
    require_signing: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.key, bytes) or len(self.key) != KEY_LEN:
            raise BridgeError(f"signing key must be {KEY_LEN} bytes, got {len(self.key)}")
        if not 0 <= self.link_id <= 255:
            raise BridgeError(f"signing link_id must be in 0..255, got {self.link_id}")

    def __repr__(self) -> str:
        # never put the secret into a log line
        return (f"SigningConfig(key=<{KEY_LEN} bytes>, link_id={self.link_id}, "
                f"sign_outgoing={self.sign_outgoing}, require_signing={self.require_signing})")


def load_signing_key(path: str | os.PathLike[str]) -> bytes:
    """Read a signing key: 32 raw bytes, or 64 hexadecimal characters (whitespace ignored).

    Raises:
        SigningKeyError: the file is missing, readable or writable by group/others (its mode
            is named), or does not hold a 32-byte key.
    """
    name = os.fspath(path)
    try:
        with open(name, "rb") as f:
            # fstat on the open file: no window between the check and the read
            mode = os.fstat(f.fileno()).st_mode
            if mode & (stat.S_IRWXG | stat.S_IRWXO):
                raise SigningKeyError(
                    name, "key file is accessible by group/others "
                    f"(mode {stat.S_IMODE(mode):04o}); chmod 600 it")
            data = f.read(4 * KEY_LEN + 1)
    except OSError as exc:
        raise SigningKeyError(name, f"cannot read key file: {exc.strerror or exc}") from exc
    if len(data) == KEY_LEN:
        return data
    text = data.strip()
    if len(text) == 2 * KEY_LEN:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    raise SigningKeyError(
        name,
        f"expected {KEY_LEN} raw bytes or {2 * KEY_LEN} hex characters, got {len(data)} bytes")


class SignatureCheck(enum.IntEnum):
    """Outcomes of :meth:`SignatureVerifier.check`."""

    OK = 0
    BAD_SIGNATURE = 1
    REPLAY = 2           # timestamp not newer than the stream's last one
    STALE_STREAM = 3     # a new stream whose first timestamp is over a minute old
    MALFORMED = 4


class SignatureVerifier:
    """Verifies signed MAVLink 2 frames and rejects replays, shared by all parsers of a link."""

    def __init__(self, key: bytes) -> None:
        self._key = key
        self._streams: OrderedDict[tuple[int, int, int], int] = OrderedDict()
        self._latest = 0  # the newest timestamp accepted from anyone

    def check(self, frame: bytes | bytearray) -> SignatureCheck:
        """Check one complete signed MAVLink 2 frame; returns the outcome.

        The stream table is only updated by frames whose signature is correct.
        """
        if len(frame) < 12 + _SIGNATURE_BLOCK_LEN:
            return SignatureCheck.MALFORMED
        expected = hashlib.sha256(self._key + frame[:-6]).digest()[:6]
        if not hmac.compare_digest(expected, bytes(frame[-6:])):
            return SignatureCheck.BAD_SIGNATURE
        timestamp = int.from_bytes(frame[-12:-6], "little")
        stream = (frame[-13], frame[5], frame[6])  # link id, source system, source component
        last = self._streams.get(stream)
        if last is None:
            now = max(self._latest, signing_timestamp_now())
            if timestamp + _NEW_STREAM_WINDOW < now:
                return SignatureCheck.STALE_STREAM
            if len(self._streams) >= _MAX_STREAMS:
                self._streams.popitem(last=False)
        elif timestamp <= last:
            return SignatureCheck.REPLAY
        else:
            self._streams.move_to_end(stream)
        self._streams[stream] = timestamp
        if timestamp > self._latest:
            self._latest = timestamp
        return SignatureCheck.OK

    @property
    def latest_timestamp(self) -> int:
        """The newest accepted timestamp; outgoing signatures must not fall behind it."""
        return self._latest
