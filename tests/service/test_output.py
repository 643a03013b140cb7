"""Output encodings per mode, from a real Allocation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from allocator import Allocator, load_vehicle
from service.config import OutputMode
from service.output import OutputSender

REPO = Path(__file__).resolve().parents[2]
VEHICLE = load_vehicle(REPO / "config" / "bluerov2.yaml")
ALLOC = Allocator(VEHICLE).allocate(np.array([40.0, 0, 0, 0, 0, 5.0]))


def sender(mode: OutputMode, channels: tuple[int, ...] = (9, 10, 11, 12, 13, 14)) -> OutputSender:
    return OutputSender(mode, channels, target_system=1, target_component=1, actuator_index=2)


def test_rc_override_channels_and_ignore_values() -> None:
    [msg] = sender(OutputMode.RC_OVERRIDE).messages(ALLOC)
    raw = [getattr(msg, f"chan{i}_raw") for i in range(1, 19)]
    assert raw[8:14] == [int(p) for p in ALLOC.pwm_us]
    assert raw[:8] == [65535] * 8 and raw[14:] == [0] * 4


def test_servo_one_command_per_channel() -> None:
    msgs = sender(OutputMode.SERVO, (1, 2, 3, 4, 5, 6)).messages(ALLOC)
    assert [(m.command, int(m.param1), int(m.param2)) for m in msgs] == [
        (183, c, int(p)) for c, p in zip(range(1, 7), ALLOC.pwm_us, strict=True)
    ]


def test_actuator_params_in_thruster_order() -> None:
    [msg] = sender(OutputMode.ACTUATOR).messages(ALLOC)
    params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6]
    np.testing.assert_allclose(params, ALLOC.command_norm)
    assert msg.command == 187 and msg.param7 == 2.0
    assert not any(math.isnan(p) for p in params)
