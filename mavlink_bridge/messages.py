"""Builders for the messages this component sends (pymavlink v20 common dialect objects).

Field semantics are those of MAVLink ``common.xml`` (message_definitions/v1.0); the ids of
the sender are filled in by :meth:`MavlinkEndpoint.send`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Collection, Mapping, Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge.errors import BridgeError

__all__ = [
    "MAV_CMD_DO_SET_ACTUATOR",
    "RC_CHANNELS",
    "RC_IGNORE_HIGH",
    "RC_IGNORE_LOW",
    "RC_RELEASE_HIGH",
    "RC_RELEASE_LOW",
    "STATUSTEXT_LEN",
    "MessageError",
    "actuator_output_status",
    "command_ack",
    "command_long",
    "do_set_actuator",
    "do_set_servo",
    "heartbeat",
    "named_value_float",
    "param_value",
    "rc_channels_override",
    "statustext",
]

UINT16_MAX = 0xFFFF
RC_CHANNELS = 18
# RC_CHANNELS_OVERRIDE (common.xml, id 70): the two channel ranges differ on purpose.
# chan1..8:  UINT16_MAX = ignore,        0 = release back to the RC radio.
# chan9..18: 0 or UINT16_MAX = ignore,   UINT16_MAX-1 = release back to the RC radio.
RC_IGNORE_LOW = UINT16_MAX
RC_RELEASE_LOW = 0
RC_IGNORE_HIGH = 0  # 0 rather than UINT16_MAX: both mean ignore, and MAVLink 2 trims trailing zeros
RC_RELEASE_HIGH = UINT16_MAX - 1

# MAV_CMD_DO_SET_ACTUATOR = 187 (common.xml): param1..6 actuator values in [-1, 1], NaN = no
# change; param7 = index of the set of six. Missing from pymavlink 2.4.49's common dialect.
MAV_CMD_DO_SET_ACTUATOR = 187
STATUSTEXT_LEN = 50        # STATUSTEXT.text is char[50]
_STATUSTEXT_MAX_CHUNKS = 256  # chunk_seq is uint8
_PARAM_ID_LEN = 16
_NAMED_VALUE_LEN = 10
_ACTUATOR_OUTPUTS = 32

_statustext_ids = itertools.count(1)


class MessageError(BridgeError, ValueError):
    """A message builder got a value the message cannot carry."""


def heartbeat(*, armed: bool, system_status: int = mavlink2.MAV_STATE_ACTIVE,
              custom_mode: int = 0) -> Any:
    """HEARTBEAT of an onboard controller (MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID).

    ``armed`` sets MAV_MODE_FLAG_SAFETY_ARMED in base_mode.
    """
    base_mode = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
    return mavlink2.MAVLink_heartbeat_message(
        mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID, base_mode,
        custom_mode, system_status, 3)


def rc_channels_override(target_system: int, target_component: int,
                         pwm_us: Mapping[int, int], *, release: Collection[int] = ()) -> Any:
    """RC_CHANNELS_OVERRIDE for up to 18 channels.

    Args:
        pwm_us: channel number (1..18) -> pulse width in µs (1..65533, never a special value).
        release: channels handed back to the RC radio (0 for 1..8, UINT16_MAX-1 for 9..18).
    Channels in neither are "ignore" (UINT16_MAX for 1..8, 0 for 9..18).

    Raises:
        MessageError: channel outside 1..18, a channel both set and released, or a pulse width
            that would alias "ignore"/"release".
    """
    values = [RC_IGNORE_LOW] * 8 + [RC_IGNORE_HIGH] * (RC_CHANNELS - 8)
    for channel, pwm in pwm_us.items():
        if not 1 <= channel <= RC_CHANNELS:
            raise MessageError(f"RC channel must be in 1..{RC_CHANNELS}, got {channel}")
        if not 0 < pwm < UINT16_MAX - 1:
            raise MessageError(f"RC channel {channel}: pwm must be in 1..{UINT16_MAX - 2} µs, "
                               f"got {pwm}")
        values[channel - 1] = int(pwm)
    for channel in release:
        if not 1 <= channel <= RC_CHANNELS:
            raise MessageError(f"RC channel must be in 1..{RC_CHANNELS}, got {channel}")
        if channel in pwm_us:
            raise MessageError(f"RC channel {channel} is both set and released")
        values[channel - 1] = RC_RELEASE_LOW if channel <= 8 else RC_RELEASE_HIGH
    return mavlink2.MAVLink_rc_channels_override_message(target_system, target_component, *values)


def command_long(target_system: int, target_component: int, command: int,
                 params: Sequence[float] = (), *, confirmation: int = 0) -> Any:
    """COMMAND_LONG with up to seven params (missing ones are 0)."""
    if len(params) > 7:
        raise MessageError(f"COMMAND_LONG takes at most 7 params, got {len(params)}")
    padded = [float(p) for p in params] + [0.0] * (7 - len(params))
    return mavlink2.MAVLink_command_long_message(target_system, target_component, command,
                                                 confirmation, *padded)


def do_set_servo(target_system: int, target_component: int, servo: int, pwm_us: int) -> Any:
    """MAV_CMD_DO_SET_SERVO: output ``servo`` (1-based instance) to ``pwm_us`` µs."""
    return command_long(target_system, target_component, mavlink2.MAV_CMD_DO_SET_SERVO,
                        (servo, pwm_us))


def do_set_actuator(target_system: int, target_component: int, values: Sequence[float],
                    *, index: int = 0) -> Any:
    """MAV_CMD_DO_SET_ACTUATOR: up to six actuator values in [-1, 1] (NaN = leave unchanged).

    ``index`` selects the set: actuators 6·index+1 .. 6·index+6. Missing values are NaN.
    """
    if len(values) > 6:
        raise MessageError(f"DO_SET_ACTUATOR takes at most 6 values, got {len(values)}")
    for v in values:
        if not (math.isnan(v) or -1.0 <= v <= 1.0):
            raise MessageError(f"DO_SET_ACTUATOR values must be in [-1, 1] or NaN, got {v}")
    padded = [float(v) for v in values] + [math.nan] * (6 - len(values))
    return command_long(target_system, target_component, MAV_CMD_DO_SET_ACTUATOR,
                        (*padded, float(index)))


def command_ack(command: int, result: int, *, target_system: int = 0,
                target_component: int = 0, progress: int = 0, result_param2: int = 0) -> Any:
    """COMMAND_ACK for ``command`` with a MAV_RESULT."""
    return mavlink2.MAVLink_command_ack_message(command, result, progress, result_param2,
                                                target_system, target_component)


def _ascii_field(text: str, limit: int, what: str) -> bytes:
    try:
        raw = text.encode("ascii")
    except UnicodeEncodeError:
        raise MessageError(f"{what} must be ASCII, got {text!r}") from None
    if len(raw) > limit:
        raise MessageError(f"{what} must be at most {limit} characters, got {text!r}")
    return raw


def param_value(param_id: str, value: float, *, index: int, count: int) -> Any:
    """PARAM_VALUE of a REAL32 parameter (id at most 16 ASCII characters)."""
    raw = _ascii_field(param_id, _PARAM_ID_LEN, "parameter id")
    return mavlink2.MAVLink_param_value_message(raw, float(value),
                                                mavlink2.MAV_PARAM_TYPE_REAL32, count, index)


def statustext(text: str, severity: int = mavlink2.MAV_SEVERITY_INFO, *,
               message_id: int | None = None) -> list[Any]:
    """STATUSTEXT, split into 50-character chunks when longer (MAVLink 2 id/chunk_seq).

    A single chunk carries id 0 ("emit immediately"). Several chunks share a non-zero id
    (``message_id`` or the next from a module counter) and count chunk_seq from 0; when the
    text is an exact multiple of 50 an empty chunk follows, because a receiver recognises the
    last chunk by a NUL in its text. Non-ASCII characters become "?"; text beyond 256 chunks
    is cut.
    """
    raw = text.encode("ascii", errors="replace")
    if len(raw) <= STATUSTEXT_LEN:
        return [mavlink2.MAVLink_statustext_message(severity, raw, 0, 0)]
    chunks = [raw[i:i + STATUSTEXT_LEN] for i in range(0, len(raw), STATUSTEXT_LEN)]
    if len(chunks[-1]) == STATUSTEXT_LEN:
        chunks.append(b"")
    chunks = chunks[:_STATUSTEXT_MAX_CHUNKS]
    if message_id is None:
        message_id = next(_statustext_ids) % 0xFFFF + 1  # 1..65535, never 0
    elif not 1 <= message_id <= 0xFFFF:
        raise MessageError(f"statustext message_id must be in 1..65535, got {message_id}")
    return [mavlink2.MAVLink_statustext_message(severity, chunk, message_id, seq)
            for seq, chunk in enumerate(chunks)]


def named_value_float(name: str, value: float, *, time_boot_ms: int) -> Any:
    """NAMED_VALUE_FLOAT (name at most 10 ASCII characters)."""
    raw = _ascii_field(name, _NAMED_VALUE_LEN, "named value name")
    return mavlink2.MAVLink_named_value_float_message(time_boot_ms & 0xFFFFFFFF, raw, float(value))


def actuator_output_status(values: Sequence[float], *, time_usec: int) -> Any:
    """ACTUATOR_OUTPUT_STATUS: the first ``len(values)`` outputs active, the rest zero."""
    if len(values) > _ACTUATOR_OUTPUTS:
        raise MessageError(f"at most {_ACTUATOR_OUTPUTS} actuator outputs, got {len(values)}")
    actuator = [float(v) for v in values] + [0.0] * (_ACTUATOR_OUTPUTS - len(values))
    active = (1 << len(values)) - 1
    return mavlink2.MAVLink_actuator_output_status_message(time_usec, active, actuator)
