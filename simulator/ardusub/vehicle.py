"""ArduSub as a companion computer meets it: who it listens to, and what its outputs carry.

The rules (reference: docs of the project, ``ardusub-companion.md``; ArduPilot master,
``ArduSub/GCS_MAVLink_Sub.cpp``, ``libraries/GCS_MAVLink/GCS_Common.cpp``,
``ArduSub/failsafe.cpp``):

- RC_CHANNELS_OVERRIDE is taken only from system id ``MAV_GCS_SYSID``; the handler does not
  look at its target fields (ArduPilot's routing, before it, handles locally only frames
  addressed to us or to all: the caller checks that). Channels 1..8: 65535 = ignore, 0 =
  release; channels 9..16: 0 and 65535 = ignore, 65534 = release; 17, 18 are not read; any
  other value is taken as it is (no range check). It refreshes the pilot-input timer. The
  script (if running) sees it first.
- MANUAL_CONTROL is taken only from ``MAV_GCS_SYSID`` with ``target`` = ``MAV_SYSID``: its
  buttons act (:mod:`simulator.ardusub.joystick`), its sticks become overrides of RC 1..6 for
  the mixer, and it refreshes the pilot-input timer.
- Pilot-input failsafe: ``FS_PILOT_TIMEOUT`` s without either → once, "Lost manual control",
  the six control inputs to neutral, and with ``FS_PILOT_INPUT`` = 2 a disarm.
- DO_SET_SERVO from any sender: ACCEPTED only on an output whose function takes it
  (Disabled, RCPassThru, sprayer, gripper, RCINn, RCINnScaled), held with no timeout;
  otherwise FAILED and a STATUSTEXT "ServoRelayEvent: Channel n is already in use", every time.
- PREFLIGHT_REBOOT_SHUTDOWN: FAILED while armed, UNSUPPORTED unless param1 is 1 or 3, else
  ACCEPTED; then :meth:`ArduSubVehicle.reboot`: disarmed, MANUAL, RC inputs and outputs as at
  power-up, boot-time parameters (``SCR_ENABLE``, ...) take their new values, the rest kept.

Outputs: :mod:`simulator.ardusub.servo_outputs` from the mixer (:mod:`simulator.ardusub.mixer`)
and the RC inputs (:mod:`simulator.ardusub.rc_input`), once per :meth:`update`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mavlink_bridge import mavlink2, statustext
from mavlink_bridge.counters import Counters
from simulator.ardusub.joystick import ArduSubMode, ButtonFunction, Joystick
from simulator.ardusub.mixer import PilotInputs, mix_motors
from simulator.ardusub.params import ACCEPTS_DO_SET_SERVO, SERVO_OUTPUTS, IdNames
from simulator.ardusub.rc_input import RC_INPUTS, RC_TRIM_US, RcInputs, RcReceiver
from simulator.ardusub.script import ScriptModel
from simulator.ardusub.servo_outputs import ServoOutputs
from simulator.base.params import ParamStore

__all__ = ["ArduSubCounters", "ArduSubVehicle"]

_log = logging.getLogger(__name__)

_UINT16_MAX = 0xFFFF
_MODE_OF_BUTTON = {
    ButtonFunction.MODE_MANUAL: ArduSubMode.MANUAL,
    ButtonFunction.MODE_STABILIZE: ArduSubMode.STABILIZE,
    ButtonFunction.MODE_DEPTH_HOLD: ArduSubMode.ALT_HOLD,
    ButtonFunction.MODE_POSHOLD: ArduSubMode.POSHOLD,
    ButtonFunction.MODE_AUTO: ArduSubMode.AUTO,
    ButtonFunction.MODE_CIRCLE: ArduSubMode.CIRCLE,
    ButtonFunction.MODE_GUIDED: ArduSubMode.GUIDED,
    ButtonFunction.MODE_ACRO: ArduSubMode.ACRO,
    ButtonFunction.MODE_SURFTRAK: ArduSubMode.SURFTRAK,
}
_FS_PILOT_DISARM = 2
_SERVO_FUNCTION_NAMES = tuple(f"SERVO{n}_FUNCTION" for n in range(1, SERVO_OUTPUTS + 1))


@dataclass
class ArduSubCounters(Counters):
    """What ArduSub took and refused (kept across reboots)."""

    rc_overrides: int = 0  # from MAV_GCS_SYSID
    rc_other_senders: int = 0  # ignored: not from MAV_GCS_SYSID
    manual_controls: int = 0
    manual_refused: int = 0  # wrong sender or target
    servo_accepted: int = 0
    servo_refused: int = 0  # FAILED (each with its STATUSTEXT)
    pilot_failsafes: int = 0
    reboots: int = 0


class ArduSubVehicle:
    """ArduSub's command handling and output loop; an :class:`OutputStage` for the simulation."""

    def __init__(self, params: ParamStore, send: Callable[[Any], None], *,
                 ids: IdNames | None = None, receiver: RcReceiver = RcReceiver.NONE,
                 armed: bool = False, script: ScriptModel | None = None) -> None:
        """``send`` publishes a message (STATUSTEXT) to every peer; nothing is sent here."""
        self.params = params
        self._in_force = params.in_force_values  # a live view: the output loop reads it
        self.ids = IdNames() if ids is None else ids
        self.receiver = receiver
        self.script = script
        self.counters = ArduSubCounters()
        self.joystick = Joystick(params.get)
        self._send = send
        self._boot(0.0, armed=armed)

    def _boot(self, now_s: float, *, armed: bool) -> None:
        self.params.boot()
        self.rc = RcInputs(self.receiver)
        self.servos = ServoOutputs()
        self.joystick.reset()
        self.armed = armed
        self.mode = ArduSubMode.MANUAL
        self._last_pilot_input_s = now_s
        self._pilot_failsafe = False
        self._motors_us = [1500] * 8
        if self.script is not None:
            self.script.boot(now_s)
        self.update(now_s)

    def _p(self, name: str) -> float:
        return self._in_force[name]

    def _say(self, text: str, severity: int = mavlink2.MAV_SEVERITY_INFO) -> None:
        for msg in statustext(text, severity):
            self._send(msg)

    @property
    def system_id(self) -> int:
        """``MAV_SYSID`` in force."""
        return int(self._p(self.ids.own))

    @property
    def gcs_system_id(self) -> int:
        """``MAV_GCS_SYSID``."""
        return int(self._p(self.ids.gcs))

    # ---------------------------------------------------------------- input

    def handle_rc_override(self, msg: Any, now_s: float) -> bool:
        """RC_CHANNELS_OVERRIDE; True when ArduSub or the script took it."""
        taken = False
        if self.script is not None:
            taken = self.script.on_rc_override(msg, now_s, self.servos)
        if msg.get_srcSystem() != self.gcs_system_id:
            self.counters.rc_other_senders += 1
            return taken
        self.counters.rc_overrides += 1
        self._last_pilot_input_s = now_s
        for ch in range(1, RC_INPUTS + 1):
            raw = int(getattr(msg, f"chan{ch}_raw", _UINT16_MAX if ch <= 8 else 0))
            if ch <= 8:
                if raw != _UINT16_MAX:
                    self.rc.set_override(ch, raw, now_s)
            elif raw not in (0, _UINT16_MAX):
                self.rc.set_override(ch, 0 if raw == _UINT16_MAX - 1 else raw, now_s)
        return True

    def handle_manual_control(self, msg: Any, now_s: float) -> bool:
        """MANUAL_CONTROL; True when ArduSub took it."""
        if msg.get_srcSystem() != self.gcs_system_id or msg.target != self.system_id:
            self.counters.manual_refused += 1
            return False
        self.counters.manual_controls += 1
        buttons = int(msg.buttons) | (int(getattr(msg, "buttons2", 0)) << 16)
        for function in self.joystick.button_events(buttons):
            self._button(function)
        overrides = self.joystick.rc_overrides(
            int(msg.x), int(msg.y), int(msg.z), int(msg.r),
            int(getattr(msg, "s", 0)), int(getattr(msg, "t", 0)))
        for ch, value in overrides.items():
            self.rc.set_override(ch, value, now_s)
        self._last_pilot_input_s = now_s
        return True

    def _button(self, function: int) -> None:
        if function == ButtonFunction.ARM or (
                function == ButtonFunction.ARM_TOGGLE and not self.armed):
            self.set_armed(True)
        elif function in (ButtonFunction.DISARM, ButtonFunction.ARM_TOGGLE):
            self.set_armed(False)
        elif function in _MODE_OF_BUTTON:
            self.set_mode(_MODE_OF_BUTTON[ButtonFunction(function)])
        else:
            text = self.joystick.act(function)
            if text is not None:
                self._say(text)

    def set_armed(self, armed: bool) -> None:
        """Arm or disarm (no arming checks are modelled)."""
        if armed != self.armed:
            _log.info("sim: ArduSub %s", "armed" if armed else "disarmed")
        self.armed = armed

    def set_mode(self, mode: ArduSubMode) -> None:
        """Change the flight mode; entering MANUAL centres the control inputs, as ArduSub."""
        if mode == ArduSubMode.MANUAL:
            self._neutral_controls()
        self.mode = mode

    def _neutral_controls(self) -> None:
        for ch in range(1, 7):
            self.rc.set_radio_in(ch, RC_TRIM_US)
        self.joystick.roll_trim = self.joystick.pitch_trim = 0

    def do_set_servo(self, param1: float, param2: float, now_s: float) -> int:
        """MAV_CMD_DO_SET_SERVO (param1 output, param2 PWM); the MAV_RESULT."""
        failed = int(mavlink2.MAV_RESULT_FAILED)
        if not (math.isfinite(param1) and math.isfinite(param2)
                and 0 <= param1 < 256 and 0 <= param2 < 65536):
            return failed  # the C++ casts to uint8/uint16: undefined outside, refused here
        output, pwm = int(param1), int(param2)
        if not 1 <= output <= SERVO_OUTPUTS:
            return failed
        if int(self._p(f"SERVO{output}_FUNCTION")) not in ACCEPTS_DO_SET_SERVO:
            self.counters.servo_refused += 1
            self._say(f"ServoRelayEvent: Channel {output} is already in use")
            return failed
        self.servos.set_servo(output, pwm, now_s)
        self.counters.servo_accepted += 1
        return int(mavlink2.MAV_RESULT_ACCEPTED)

    def reboot_result(self, param1: float) -> int:
        """The MAV_RESULT of a PREFLIGHT_REBOOT_SHUTDOWN; ACCEPTED means reboot now."""
        if self.armed:
            return int(mavlink2.MAV_RESULT_FAILED)
        if param1 not in (1.0, 3.0):
            return int(mavlink2.MAV_RESULT_UNSUPPORTED)
        return int(mavlink2.MAV_RESULT_ACCEPTED)

    def reboot(self, now_s: float) -> None:
        """Power-cycle the autopilot's state; parameters are kept."""
        self.counters.reboots += 1
        pending = self.params.pending_reboot()
        if self.ids.own in pending:
            _log.warning("sim: %s is now %g, but the simulator keeps its link's system id %d "
                         "until restarted", self.ids.own, self.params.get(self.ids.own),
                         self.system_id)
        _log.info("sim: ArduSub rebooting (new boot-time values: %s)", pending or "none")
        self._boot(now_s, armed=False)
        self._say("ArduSub V4.7.0-dev (simulated) rebooted")

    # ---------------------------------------------------------------- output loop

    def update(self, now_s: float) -> None:
        """One loop of ArduSub at simulation time ``now_s``."""
        p = self._in_force
        self.rc.update(now_s, p["RC_OVERRIDE_TIME"])
        self._check_pilot_input(now_s)
        if self.script is not None:
            self.script.update(now_s, self.servos)
        inputs = None
        if self.armed:
            norm = self.rc.norm_input
            inputs = PilotInputs(roll=norm(2), pitch=norm(1), yaw=norm(4), throttle=norm(3),
                                 forward=norm(5), lateral=norm(6))
        self._motors_us = mix_motors(inputs, p.__getitem__, int(p["FRAME_CONFIG"]))
        self.servos.update(now_s, [int(p[name]) for name in _SERVO_FUNCTION_NAMES], self.rc,
                           self._motors_us, p.__getitem__)

    def _check_pilot_input(self, now_s: float) -> None:
        action = int(self._p("FS_PILOT_INPUT"))
        if action == 0 or now_s < self._last_pilot_input_s + self._p("FS_PILOT_TIMEOUT"):
            self._pilot_failsafe = False
            return
        if self._pilot_failsafe:
            return
        self._pilot_failsafe = True
        self.counters.pilot_failsafes += 1
        self._say("Lost manual control", mavlink2.MAV_SEVERITY_CRITICAL)
        self._neutral_controls()
        if action == _FS_PILOT_DISARM:
            self.set_armed(False)

    def button_presses(self) -> dict[str, int]:
        """Joystick button presses by function name (``arm``, ``mode_manual``, ...), sorted."""
        presses = self.joystick.presses

        def name(function: int) -> str:
            try:
                return ButtonFunction(function).name.lower()
            except ValueError:
                return f"function{function}"

        return {name(f): presses[f] for f in sorted(presses)}

    @property
    def pilot_failsafe(self) -> bool:
        """True while the pilot-input failsafe is active."""
        return self._pilot_failsafe

    def pulse_us(self, output: int) -> int:
        """What ``output`` (1-based) carries (µs; 0 = no pulse)."""
        return self.servos.pulse_us(output)

    def motor_us(self, motor: int) -> int:
        """The mixer's PWM for ``motor`` (1-based), whatever output carries it."""
        return self._motors_us[motor - 1] if 1 <= motor <= len(self._motors_us) else 0
