"""The pilot's joystick buttons end to end: the daemon's own act in the daemon and never reach
the simulator's ArduSub (which counts every press it sees, `ArduSub/joystick.cpp` rules), while
ArduSub's own buttons (disarm, arm) reach it, and its arm arms both (script mode: the daemon
follows ArduSub's armed bit).

On simulated time (`start_sim_stack`); a 20 Hz pymavlink ground station
(`tests.support.simstack.SimPilot`) presses the buttons by number, as QGroundControl sends a
gamepad's buttons to a submarine.
"""

from __future__ import annotations

from typing import Any

from tests.e2e.e2e_helpers import DAEMON_COMPONENT
from tests.support.simstack import SimPilot, SimStack

PRESS_S = 0.3
STABILIZE, MANUAL = 0, 19


def _press(pilot: SimPilot, button: int) -> None:
    pilot.buttons = 1 << button
    pilot.stack.run_for(PRESS_S)
    pilot.buttons = 0
    pilot.stack.run_for(PRESS_S)


def _heartbeat(gcs: Any, component: int, custom_mode: int) -> Any:
    return gcs.recv("HEARTBEAT", 3.0, lambda m: m.get_srcSystem() == 1
                    and m.get_srcComponent() == component and m.custom_mode == custom_mode)


def _heartbeat_disarmed(gcs: Any) -> Any:
    return gcs.recv("HEARTBEAT", 3.0, lambda m: (m.get_srcSystem(), m.get_srcComponent())
                    == (1, 1) and not m.base_mode & 128)  # MAV_MODE_FLAG_SAFETY_ARMED


def test_daemon_buttons_stay_with_it_and_ardusubs_arm_button_reaches_ardusub(
        start_sim_stack: Any, gcs_for: Any) -> None:
    stack: SimStack = start_sim_stack(log_level="INFO", sim_telemetry_rate_hz=50.0)
    gcs = gcs_for(stack)
    stack.wait_preflight()
    with stack.pilot(gcs) as pilot:
        stack.run_for(0.5)
        assert stack.status()["pilot"]["gain"] == 1.0  # the stack flies at full gain
        _press(pilot, 12)  # gain_dec on ArduSub, gain_down here
        _press(pilot, 3)  # mode_stabilize on ArduSub, the assist mode here
        assert _heartbeat(gcs, DAEMON_COMPONENT, STABILIZE) is not None, stack.status()
        assert _heartbeat(gcs, 1, MANUAL) is not None  # ArduSub's own mode never changed
        assert stack.status()["armed"] is False
        # the simulator's ArduSub starts armed: its own disarm and arm buttons (4, 6) reach it
        _press(pilot, 4)
        assert _heartbeat_disarmed(gcs) is not None
        _press(pilot, 6)
        stack.run_until(lambda: stack.status()["armed"], 5.0)
        status = stack.status()
        assert status["armed"] and status["autopilot"]["armed"], status["autopilot"]
        assert status["pilot"]["gain"] == 0.75 and status["pilot"]["presses"] == 2
    # ArduSub saw the arm press and nothing of the daemon's buttons (no gain_dec, no mode)
    assert stack.autopilot is not None
    assert stack.autopilot.button_presses() == {"arm": 1, "disarm": 1}
