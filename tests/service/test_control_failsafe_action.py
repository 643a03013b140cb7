"""ThrustControl in process: the failsafe action, its bounds, neutral for good on stop, the
slew limit's restarts.

The daemon's ThrustControl as `rovalloc run` builds it, no links: MANUAL_CONTROL frames through
pymavlink's codec, the assists fed ATTITUDE and SCALED_PRESSURE2 dated now. Its clock is the
test's (`ManualClock`): time passes when the test says so, exactly, however busy the machine.
"""

from __future__ import annotations

from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from allocator import load_vehicle
from service.assist import AssistMode
from service.config.daemon_config import ServiceConfig
from service.daemon.control import FailsafeEvent, ThrustControl
from service.params.registry import ParameterRegistry
from service.params.table import build_specs, make_validator
from tests.support.procs import VEHICLE_FILE

TIMEOUT_S = 0.1
_SENDER = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)


class ManualClock:
    """A monotonic clock that moves only when told (seconds)."""

    def __init__(self) -> None:
        self.now_s = 1000.0

    def __call__(self) -> float:
        return self.now_s

    def sleep(self, dt_s: float) -> None:
        self.now_s += dt_s


def _frame(msg: Any) -> Any:
    data = msg.pack(_SENDER)
    _SENDER.seq = (_SENDER.seq + 1) % 256  # what MAVLink.send does after packing
    return mavlink2.MAVLink(None).parse_char(data)


def _control(action: int, hold_s: float = 30.0) -> ThrustControl:
    vehicle = load_vehicle(VEHICLE_FILE)
    config = ServiceConfig(source="<test>", vehicle=VEHICLE_FILE)
    registry = ParameterRegistry(build_specs(config, vehicle), None,
                                 validator=make_validator(vehicle))
    registry.set_many({"FS_TIMEOUT": TIMEOUT_S, "FS_ACTION": action, "FS_HOLD_S": hold_s,
                       "JS_GAIN_DEFAULT": 1.0})  # full sticks: the whole full-stick wrench
    control = ThrustControl(config, vehicle, registry, clock=ManualClock())
    control.arming.command(True)
    return control


def _sense(control: ThrustControl, depth_m: float = 2.0) -> None:
    now = control.clock()
    for dt in (-0.04, -0.02, 0.0):
        control.assists.on_autopilot(_frame(_SENDER.attitude_encode(0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                                                    0.0)), now + dt)
        control.assists.on_autopilot(_frame(_SENDER.scaled_pressure2_encode(
            0, 1013.25 + 1000.0 * 9.81 * depth_m / 100.0, 0.0, 1500)), now + dt)


def _pilot(control: ThrustControl, x: int, z: int) -> None:
    assert control.on_manual_control(_frame(_SENDER.manual_control_encode(1, x, 0, z, 0, 0)),
                                     None)


def _lose(control: ThrustControl) -> int:
    """Wait out the timeout (sensing fresh meanwhile) and tick: the failsafe event."""
    deadline = control.clock() + TIMEOUT_S + 0.02
    while control.clock() < deadline:
        _sense(control)
        control.clock.sleep(0.01)
    return control.tick(control.clock())


def test_hold_depth_is_the_assists_command_not_the_stale_sticks() -> None:
    control = _control(action=1)
    _sense(control)
    _pilot(control, x=800, z=100)  # full ahead, diving: what a replay would keep doing
    assert control.command.thrust_n[:4].any() and control.command.thrust_n[4:].any()
    assert _lose(control) == FailsafeEvent.LOST
    assert control.failsafe and control.fs.active
    assert control.assists.mode is AssistMode.DEPTH_HOLD
    cmd = control.command
    # nothing of the sticks: no surge at all, the verticals only the depth loop's (at its
    # target, at rest, its integral term started from zero: about nothing yet)
    assert list(cmd.thrust_n[:4]) == [0.0] * 4
    assert max(abs(f) for f in cmd.thrust_n[4:]) < 1.0
    for _ in range(5):  # the refresh goes on holding
        _sense(control, 2.05)  # 5 cm deeper: the depth loop pushes up (negative Z thrust)
        control.tick(control.pacer.refresh_due_s)
    assert control.fs.holding(control.clock(), control.assists.mode)
    assert all(f < 0.0 for f in control.command.thrust_n[4:])
    assert list(control.command.thrust_n[:4]) == [0.0] * 4


@pytest.mark.parametrize("why", ["neutral action", "no depth", "disarmed"])
def test_neutral_when_the_action_cannot_hold(why: str) -> None:
    control = _control(action=0 if why == "neutral action" else 1)
    if why != "no depth":
        _sense(control)
    _pilot(control, x=800, z=100)
    if why == "disarmed":
        control.arming.command(False)
        control.neutral_now()
    control.tick(control.clock())
    deadline = control.clock() + TIMEOUT_S + 0.02
    while control.clock() < deadline:
        if why != "no depth":
            _sense(control)
        control.clock.sleep(0.01)
    assert control.tick(control.clock()) == FailsafeEvent.LOST
    assert not control.fs.active and control.fs.doing == "thrusters neutral"
    assert control.command is control.neutral


def test_the_hold_ends_in_neutral_after_fs_hold_s() -> None:
    control = _control(action=1, hold_s=1.0)
    _sense(control)
    _pilot(control, x=0, z=500)
    _lose(control)
    assert control.fs.active
    since = control.clock()
    while control.clock() - since < 1.05:
        _sense(control)
        control.tick(control.clock())
        control.clock.sleep(0.02)
    assert not control.fs.active and control.command is control.neutral
    assert any("held depth 1 s" in text for _, text in control.notices), control.notices


def test_after_a_stop_no_refresh_commands_thrust_again() -> None:
    control = _control(action=0)
    _pilot(control, x=800, z=500)
    assert control.command.thrust_n.any()
    control.neutral_now(final=True)
    for _ in range(3):  # input still fresh: a refresh would have resent the pilot's demand
        control.tick(control.pacer.refresh_due_s)
        assert control.command is control.neutral


def test_motor_direction_mirrors_the_bounds_and_a_refused_rebuild_puts_both_back() -> None:
    control = _control(action=0)
    registry = control.registry
    assert registry.set("MOT2_DIR", -1).ok
    assert (registry.get("THR2_FMAX"), registry.get("THR2_FMIN")) == pytest.approx((39.9, -51.4))
    # set back: mirrored back
    assert registry.set("MOT2_DIR", 1).ok
    assert (registry.get("THR2_FMAX"), registry.get("THR2_FMIN")) == pytest.approx((51.4, -39.9))
    # restoring after a refused rebuild puts the values back as they were, unmirrored
    control.restore_params({"MOT2_DIR": -1, "THR2_FMAX": 51.4, "THR2_FMIN": -39.9})
    assert registry.get("MOT2_DIR") == -1 and not control.restoring
    assert (registry.get("THR2_FMAX"), registry.get("THR2_FMIN")) == pytest.approx((51.4, -39.9))


def test_the_slew_limit_restarts_from_zero_after_a_disarm_and_a_failsafe() -> None:
    control = _control(action=0)
    assert control.registry.set("SLEW_X", 2.0).ok
    full_x = control.pilot.full_stick[0]
    deadline = control.clock() + 0.7  # 2 full sticks per second: full in 0.5 s
    while control.clock() < deadline:
        _pilot(control, x=1000, z=500)
        control.clock.sleep(0.01)
    assert control.command.tau_achieved[0] > 0.9 * full_x
    for reset in ("disarm", "failsafe"):
        if reset == "disarm":
            control.arming.command(False)
            control.neutral_now()
            assert control.command is control.neutral  # neutral at once, not ramped down
            control.arming.command(True)
            control.neutral_now()  # what the daemon does on every arming change
        else:
            _lose(control)
            assert control.command is control.neutral
        _pilot(control, x=1000, z=500)  # the stick still full: no step back to full
        assert control.command.tau_achieved[0] < 0.1 * full_x, reset


def test_fs_action_set_to_0_during_a_hold_ends_it() -> None:
    control = _control(action=1)
    _sense(control)
    _pilot(control, x=0, z=500)
    _lose(control)
    assert control.fs.active
    assert control.registry.set("FS_ACTION", 0).ok
    _sense(control)
    control.tick(control.clock())
    assert not control.fs.active and control.command is control.neutral
    assert any("FS_ACTION 0" in text for _, text in control.notices), control.notices
