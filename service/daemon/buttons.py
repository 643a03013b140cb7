"""The daemon's joystick buttons at work: gain steps, arming and the assist modes.

`PilotButtons.on_frame` runs on the hot path for every MANUAL_CONTROL that `ThrustControl`
accepted, before its sticks are mapped (as ArduSub handles the buttons before the axes), so a
gain step applies to the frame that carries it. The press edges come from
`service.pilot.buttons.ButtonEdges`; the functions act through the same paths as their
MAVLink commands:

* ``gain_up`` / ``gain_down``: `PilotGain.step`; every press and every gain change from a
  parameter is said as STATUSTEXT ``#Gain: 75%`` (INFO), as ArduSub does, and logged (through
  `ThrustControl.notices`: said by the output loop, never from the hot path);
* ``arm`` / ``disarm``: the arming of MAV_CMD_COMPONENT_ARM_DISARM (`AutopilotLink.request_arm`:
  refused while preflight has not passed, passed on to the autopilot in script mode);
* ``mode_*``: the assists' mode request of MAV_CMD_DO_SET_MODE (refused without sensing, with
  the reason as STATUSTEXT);
* ``reserved``: nothing (the button is only kept from the autopilot).

The gain is also sent as NAMED_VALUE_FLOAT ``PILOT_GAIN`` with the telemetry and is in the
status file (``pilot.gain``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from mavlink_bridge import Clock, mavlink2, named_value_float
from service.assist import AssistMode
from service.config.daemon_config import PilotConfig
from service.config.pilot_controls import ButtonFunction
from service.pilot.buttons import ButtonEdges
from service.pilot.gain import gain_text
from service.pilot.mapping import PilotMapper

__all__ = ["NAME_GAIN", "PilotButtons"]

NAME_GAIN = "PILOT_GAIN"
_INFO = mavlink2.MAV_SEVERITY_INFO
_MODES = {
    ButtonFunction.MODE_MANUAL: AssistMode.MANUAL,
    ButtonFunction.MODE_STABILIZE: AssistMode.STABILIZE,
    ButtonFunction.MODE_DEPTH_HOLD: AssistMode.DEPTH_HOLD,
}

Notify = Callable[[int, str], None]


class PilotButtons:
    """The owned buttons of the pilot in control, and what each press does."""

    def __init__(self, config: PilotConfig, mapper: PilotMapper, *,
                 arm: Callable[[bool, str], int],
                 set_mode: Callable[[AssistMode, float], Any], notify: Notify,
                 clock: Clock = time.monotonic) -> None:
        """`arm(arm, why)` arms or disarms as a command would; `set_mode(mode, now_s)` asks the
        assists for a mode; `notify(severity, text)` has a text logged and said (STATUSTEXT);
        `clock` (s) times the presses and the mode requests (the daemon's clock)."""
        self.clock = clock
        self.edges = ButtonEdges(config.buttons)
        self.mapper = mapper
        self._arm = arm
        self._set_mode = set_mode
        self._notify = notify
        self.mask = self.edges.mask
        mapper.gain.listeners.append(self._gain_changed)

    def on_frame(self, msg: Any, first: bool) -> None:
        """One accepted MANUAL_CONTROL (`first`: it ends a silence, so nothing held counts)."""
        bits = (msg.buttons | msg.buttons2 << 16) & self.mask
        presses = self.edges.presses((msg.get_srcSystem(), msg.get_srcComponent()),
                                     msg.get_seq(), bits, self.clock(), first)
        for function in presses:
            self._act(function)

    def _act(self, function: ButtonFunction) -> None:
        if function is ButtonFunction.GAIN_UP:
            self.mapper.gain.step(+1)
        elif function is ButtonFunction.GAIN_DOWN:
            self.mapper.gain.step(-1)
        elif function is ButtonFunction.ARM:
            self._arm(True, "joystick button")
        elif function is ButtonFunction.DISARM:
            self._arm(False, "joystick button")
        elif function in _MODES:
            self._set_mode(_MODES[function], self.clock())

    def _gain_changed(self, gain: float) -> None:
        self._notify(_INFO, gain_text(gain))

    def telemetry(self) -> list[Any]:
        """NAMED_VALUE_FLOAT ``PILOT_GAIN``: the gain in force (fraction of full stick)."""
        t_ms = round(self.clock() * 1000.0) & 0xFFFFFFFF
        return [named_value_float(NAME_GAIN, self.mapper.gain.value, time_boot_ms=t_ms)]

    def status(self) -> dict[str, Any]:
        """The status file's ``pilot`` additions: the gain, its limits, the buttons."""
        limits = self.mapper.gain.limits
        return {
            "gain": self.mapper.gain.value,
            "gain_limits": {"default": limits.default, "min": limits.low,
                            "max": limits.high_in_force, "steps": limits.steps},
            "buttons": {str(k): v.value for k, v in self.edges.functions.items()},
            **self.edges.counters.as_dict(),
        }
