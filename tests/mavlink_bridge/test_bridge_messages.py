"""Message builders, checked by encoding and decoding with pymavlink."""

from __future__ import annotations

import math
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge import (
    MAV_CMD_DO_SET_ACTUATOR,
    MessageError,
    actuator_output_status,
    command_ack,
    command_long,
    do_set_actuator,
    do_set_servo,
    heartbeat,
    named_value_float,
    param_value,
    rc_channels_override,
    statustext,
)


def roundtrip(msg: Any) -> Any:
    frame = msg.pack(mavlink2.MAVLink(None, srcSystem=1, srcComponent=191))
    decoded = mavlink2.MAVLink(None).parse_buffer(frame)
    assert decoded is not None and len(decoded) == 1
    return decoded[0]


def channels(msg: Any) -> list[int]:
    return [getattr(msg, f"chan{i}_raw") for i in range(1, 19)]


def test_heartbeat_identity_and_armed_bit() -> None:
    armed, disarmed = roundtrip(heartbeat(armed=True)), roundtrip(heartbeat(armed=False))
    assert armed.type == mavlink2.MAV_TYPE_ONBOARD_CONTROLLER
    assert armed.autopilot == mavlink2.MAV_AUTOPILOT_INVALID
    assert armed.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    assert not disarmed.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    assert armed.mavlink_version == 3


def test_rc_override_ignore_values_per_channel_range() -> None:
    msg = roundtrip(rc_channels_override(1, 1, {}))
    # common.xml: chan1..8 ignore = UINT16_MAX; chan9..18 ignore = 0 (or UINT16_MAX)
    assert channels(msg) == [65535] * 8 + [0] * 10


def test_rc_override_values_and_release_per_channel_range() -> None:
    msg = roundtrip(rc_channels_override(1, 1, {1: 1500, 6: 1900, 9: 1100, 18: 1600},
                                         release=[2, 10]))
    values = channels(msg)
    assert (values[0], values[5], values[8], values[17]) == (1500, 1900, 1100, 1600)
    assert values[1] == 0          # chan1..8 release = 0
    assert values[9] == 65534      # chan9..18 release = UINT16_MAX-1
    assert values[2] == 65535 and values[10] == 0
    assert (msg.target_system, msg.target_component) == (1, 1)


@pytest.mark.parametrize(
    ("pwm", "release"),
    [({0: 1500}, ()), ({19: 1500}, ()), ({1: 0}, ()), ({1: 65534}, ()), ({9: 65535}, ()),
     ({}, (0,)), ({3: 1500}, (3,))],
)
def test_rc_override_refuses_values_that_alias_special_meanings(pwm: dict[int, int],
                                                                release: tuple[int, ...]) -> None:
    with pytest.raises(MessageError):
        rc_channels_override(1, 1, pwm, release=release)


def test_statustext_short_is_one_chunk_with_id_zero() -> None:
    (msg,) = statustext("thrusters armed", mavlink2.MAV_SEVERITY_NOTICE)
    decoded = roundtrip(msg)
    assert decoded.text == "thrusters armed" and decoded.id == 0 and decoded.chunk_seq == 0
    assert decoded.severity == mavlink2.MAV_SEVERITY_NOTICE
    assert len(statustext("x" * 50)) == 1


def test_statustext_long_is_chunked_and_reassembles() -> None:
    text = "".join(chr(ord("a") + i % 26) for i in range(120))
    decoded = [roundtrip(m) for m in statustext(text, message_id=77)]
    assert [m.chunk_seq for m in decoded] == [0, 1, 2]
    assert {m.id for m in decoded} == {77}
    assert "".join(m.text for m in decoded) == text
    assert all(len(m.text) <= 50 for m in decoded)


def test_statustext_exact_multiple_ends_with_an_empty_chunk() -> None:
    chunks = statustext("y" * 100)
    assert len(chunks) == 3 and chunks[0].id != 0 and len({m.id for m in chunks}) == 1
    assert roundtrip(chunks[2]).text == ""
    assert statustext("é" * 60)[0].text.startswith("?")


def test_command_long_and_servo_and_actuator() -> None:
    servo = roundtrip(do_set_servo(1, 1, 3, 1700))
    assert servo.command == mavlink2.MAV_CMD_DO_SET_SERVO
    assert (servo.param1, servo.param2, servo.param3) == (3.0, 1700.0, 0.0)
    act = roundtrip(do_set_actuator(1, 1, [0.5, -1.0], index=1))
    assert act.command == MAV_CMD_DO_SET_ACTUATOR == 187
    assert (act.param1, act.param2) == (0.5, -1.0)
    assert all(math.isnan(p) for p in (act.param3, act.param4, act.param5, act.param6))
    assert act.param7 == 1.0
    with pytest.raises(MessageError):
        do_set_actuator(1, 1, [1.5])
    with pytest.raises(MessageError):
        do_set_actuator(1, 1, [0.0] * 7)
    with pytest.raises(MessageError):
        command_long(1, 1, 400, [0.0] * 8)


def test_command_ack() -> None:
    ack = roundtrip(command_ack(400, mavlink2.MAV_RESULT_DENIED, target_system=255,
                                target_component=190))
    assert (ack.command, ack.result, ack.target_system, ack.target_component) == \
        (400, mavlink2.MAV_RESULT_DENIED, 255, 190)


def test_param_value_is_real32_with_short_ids() -> None:
    msg = roundtrip(param_value("ALLOC_MODE", 2.0, index=3, count=10))
    assert (msg.param_id, msg.param_value, msg.param_type, msg.param_index, msg.param_count) == \
        ("ALLOC_MODE", 2.0, mavlink2.MAV_PARAM_TYPE_REAL32, 3, 10)
    assert roundtrip(param_value("A" * 16, 1.0, index=0, count=1)).param_id == "A" * 16
    with pytest.raises(MessageError):
        param_value("A" * 17, 1.0, index=0, count=1)


def test_named_value_float_and_actuator_output_status() -> None:
    nv = roundtrip(named_value_float("scale", 0.5, time_boot_ms=1234))
    assert (nv.name, nv.value, nv.time_boot_ms) == ("scale", 0.5, 1234)
    with pytest.raises(MessageError):
        named_value_float("x" * 11, 0.0, time_boot_ms=0)
    status = roundtrip(actuator_output_status([1500.0] * 6, time_usec=99))
    assert status.active == 0b111111 and status.actuator[:7] == [1500.0] * 6 + [0.0]
    assert status.time_usec == 99
    with pytest.raises(MessageError):
        actuator_output_status([0.0] * 33, time_usec=0)
