"""The daemon's dealings with the autopilot beyond thruster commands.

* Preflight (`service.autopilot.preflight`): fed the autopilot's HEARTBEAT, PARAM_VALUE and boot
  clock; its result gates arming, resolves rc_override's source system (`auto`), opens servo
  outputs to DO_SET_SERVO one by one, and a restart (autopilot reboot) disarms.
* Arming: an arm refused while preflight has not passed (`arm_refusal`); in the script output
  mode an arm/disarm to our component is also sent to the autopilot, and the autopilot's armed
  bit is followed (one action arms both); an autopilot that refuses our arm disarms us too.
* The pilot's MANUAL_CONTROL re-encoded for the autopilot (`service.autopilot.manual`) without
  the daemon's own buttons (`pilot.buttons`, acted on by `service.daemon.buttons`), unless the
  link is shared (behind a MAVLink router the autopilot gets the pilot's own frames).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from allocator import Vehicle
from mavlink_bridge import Clock, MavlinkEndpoint, command_long, mavlink2
from mavlink_bridge.ratelimit import RateLimitedLog
from service.autopilot.manual import ManualForwarder
from service.autopilot.preflight import Preflight, PreflightState
from service.autopilot.requirements import settings_from_config
from service.autopilot.script import SCRIPT_VERSION
from service.config.daemon_config import OutputMode, ServiceConfig
from service.daemon.buttons import PilotButtons
from service.daemon.control import ThrustControl
from service.pilot.buttons import owned_mask

__all__ = ["AutopilotLink"]

_log = logging.getLogger(__name__)
_ARM_DISARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
_ARMED_FLAG = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
_SERVO_FINDING = "SERVO{}_FUNCTION"

Say = Callable[[str, int], None]


class AutopilotLink:
    """Preflight, arming with the autopilot, and the pilot's buttons for it."""

    def __init__(self, config: ServiceConfig, vehicle: Vehicle, control: ThrustControl, *,
                 say: Say, armed_changed: Callable[[str], None],
                 clock: Clock | None = None) -> None:
        """``clock`` (s) times the preflight and the buttons; None: ``control``'s clock (one
        clock for the daemon's decisions)."""
        self.clock: Clock = control.clock if clock is None else clock
        self.config = config
        self.control = control
        self.mode = config.output.mode
        self.ids = (config.links.autopilot_system_id, config.links.autopilot_component_id)
        self.own_component = config.identity.component_id
        self.follow = config.arming.follow_autopilot or self.mode is OutputMode.SCRIPT
        self.endpoint: MavlinkEndpoint | None = None
        self.shared = False
        self._say = say
        self._rl = RateLimitedLog(_log, 10.0)
        self._armed_changed = armed_changed
        self._arm_when_passed = config.arming.start_armed
        control.arming.command(False)  # nothing is armed before the autopilot is checked
        settings = settings_from_config(config, vehicle, script_version=float(SCRIPT_VERSION))
        self.preflight = Preflight(settings, target_system=self.ids[0],
                                   target_component=self.ids[1], send=self._send, report=say,
                                   clock=self.clock)
        self.preflight.listeners.append(self._on_preflight)
        self.buttons = PilotButtons(
            config.pilot, control.pilot, arm=self.request_arm, set_mode=control.assists.request,
            notify=control.notice, clock=self.clock)
        control.set_buttons_handler(self.buttons.on_frame)
        self.manual = ManualForwarder(config.autopilot.fallback, owned_mask(config.pilot.buttons))
        self._forward_manual = True

    def attach(self, endpoint: MavlinkEndpoint, *, shared: bool) -> None:
        """The autopilot link is open (`shared`: the same socket as the ground station's)."""
        self.endpoint = endpoint
        self.shared = shared
        self._forward_manual = not shared

    def _send(self, msg: Any) -> None:
        if self.endpoint is not None:
            self.endpoint.send(msg)

    # ------------------------------------------------------------------ from the autopilot

    def on_message(self, msg: Any, for_us: bool) -> bool:
        """Any message from the autopilot's own ids; True when it refused an output command."""
        mtype = msg.get_type()
        if mtype == "HEARTBEAT":
            self.preflight.on_heartbeat(msg)
            if self.follow:
                self._follow(bool(msg.base_mode & _ARMED_FLAG))
        elif mtype == "PARAM_VALUE":
            self.preflight.on_param_value(msg)
        elif mtype == "COMMAND_ACK":
            if for_us and msg.command == _ARM_DISARM:
                self._on_arm_ack(msg)
            elif for_us:
                return self.control.output.on_command_ack(msg)
        elif mtype in ("SYSTEM_TIME", "ATTITUDE"):
            self.preflight.on_boot_time(int(msg.time_boot_ms))
        return False

    def _follow(self, autopilot_armed: bool) -> None:
        arming = self.control.arming
        if not arming.observe(autopilot_armed) or autopilot_armed == arming.armed:
            return
        if autopilot_armed and (reason := self.preflight.refusal()) is not None:
            _log.warning("autopilot armed, thrust allocator not: %s", reason)
            self._say(f"Autopilot armed, thrust allocator refused: {reason}",
                      mavlink2.MAV_SEVERITY_CRITICAL)
            return
        arming.command(autopilot_armed)
        self._armed_changed("autopilot")

    def _on_arm_ack(self, msg: Any) -> None:
        if msg.result == mavlink2.MAV_RESULT_ACCEPTED or not self.control.arming.armed:
            return
        self.control.arming.command(False)
        self._say(f"Autopilot refused to arm (result {msg.result}): thrust allocator disarmed",
                  mavlink2.MAV_SEVERITY_CRITICAL)
        self._armed_changed("the autopilot refused to arm")

    # ------------------------------------------------------------------ arming

    def arm_refusal(self) -> str | None:
        """Why an arm must be refused now (None: it may go ahead)."""
        return self.preflight.refusal()

    def on_command(self, msg: Any) -> int:
        """A COMMAND_LONG addressed to our component; returns the MAV_RESULT to answer."""
        if msg.command == _ARM_DISARM:
            return self.on_arm_command(msg)
        self.control.counters.unsupported_commands += 1
        return int(mavlink2.MAV_RESULT_UNSUPPORTED)

    def on_arm_command(self, msg: Any) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM addressed to our component; returns the MAV_RESULT.

        Only param1 0 or 1 is obeyed (the spec's values; NaN or 0.7 are refused). An arm is
        refused while preflight has not passed, with the reason in a STATUSTEXT. In the script
        mode the autopilot is sent the same command (one action arms both).
        """
        counters = self.control.counters
        counters.arm_commands += 1
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.param1 not in (0.0, 1.0):
            counters.arm_refused += 1
            self._rl.log(logging.WARNING, "arm", "arm/disarm with param1=%r from %d/%d "
                         "refused (must be 0 or 1)", msg.param1, *src)
            return int(mavlink2.MAV_RESULT_DENIED)
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                  msg.param7)
        return self.request_arm(msg.param1 == 1.0, f"command from {src[0]}/{src[1]}", params)

    def request_arm(self, arm: bool, why: str, params: tuple[float, ...] = ()) -> int:
        """Arm or disarm (`why` names the source: a command, a joystick button); returns the
        MAV_RESULT. An arm is refused while preflight has not passed; in the script mode the
        autopilot is sent the same command (`params`, or just param1)."""
        refusal = self.arm_refusal() if arm else None
        if refusal is not None:
            self.control.counters.arm_denied += 1
            _log.warning("arm (%s) refused: %s", why, refusal)
            self._say(f"Arming refused: {refusal}", mavlink2.MAV_SEVERITY_CRITICAL)
            return int(mavlink2.MAV_RESULT_DENIED)
        if self.control.arming.command(arm):
            self._armed_changed(why)
        if self.mode is OutputMode.SCRIPT:
            self._send(command_long(self.ids[0], self.ids[1], _ARM_DISARM,
                                    params or (1.0 if arm else 0.0,)))
        return int(mavlink2.MAV_RESULT_ACCEPTED)

    def _arm_both(self, why: str) -> None:
        if self.control.arming.command(True):
            self._armed_changed(why)
        if self.mode is OutputMode.SCRIPT:
            self._send(command_long(self.ids[0], self.ids[1], _ARM_DISARM, (1.0,)))

    def status(self) -> dict[str, Any]:
        """The status file's ``preflight`` and ``autopilot`` fields."""
        output = self.control.output
        return {
            "preflight": self.preflight.as_dict(),
            "autopilot": {
                "armed": self.control.arming.autopilot_armed,
                "source_system": output.source_system,
                "servo_allowed": sorted(output.servo_allowed),
                "manual": self.manual.counters.as_dict(),
            },
        }

    # ------------------------------------------------------------------ pilot input

    def on_manual_control(self, msg: Any) -> None:
        """An accepted MANUAL_CONTROL of the pilot: its buttons (and sticks) to the autopilot."""
        endpoint = self.endpoint
        if self._forward_manual and endpoint is not None:
            self.manual.forward(msg, endpoint)

    # ------------------------------------------------------------------ preflight results

    def _on_preflight(self, preflight: Preflight) -> None:
        output = self.control.output
        done = preflight.state in (PreflightState.PASSED, PreflightState.REFUSED)
        if self.mode is OutputMode.SERVO:
            blocked = {f.parameter for f in preflight.findings if f.fatal}
            allowed = frozenset(c for c in output.channels
                                if done and _SERVO_FINDING.format(c) not in blocked)
            output.allow_servo_outputs(allowed)
        if self.mode is OutputMode.RC_OVERRIDE and self.config.output.source_system is None:
            output.set_source_system(preflight.resolved_gcs_sysid() if done else None)
        if preflight.state is PreflightState.WAITING and self.control.arming.armed:
            self.control.arming.command(False)
            self._say("Thrust allocator disarmed: the autopilot is being checked again",
                      mavlink2.MAV_SEVERITY_CRITICAL)
            self._armed_changed("autopilot lost or rebooted")
        elif preflight.state is PreflightState.REFUSED and self.control.arming.armed:
            self.control.arming.command(False)
            self._armed_changed("preflight refused the autopilot's set-up")
        if done and self._arm_when_passed:
            self._arm_when_passed = False  # the first check only: a later fix never arms
            if preflight.state is PreflightState.PASSED:
                self._arm_both("arming.start_armed, once preflight passed")
            else:
                _log.warning("arming.start_armed: not armed, preflight refused")
