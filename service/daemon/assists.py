"""The pilot assists in the daemon: sensing from the autopilot link, modes, the corrections.

`DaemonAssists` sits between the pilot mapping and the allocator (`ThrustControl` calls it):
every output cycle and every accepted MANUAL_CONTROL, `allocate` runs `AssistController.update`
on the latest estimate and sticks and allocates the pilot's wrench with the correction as the
priority (`Allocator.allocate_priority`): the pilot yields to the assists, never the other way
round. In MANUAL with no correction it is the plain `Allocator.allocate` of today.

Sensing: ATTITUDE, SCALED_PRESSURE2 and GLOBAL_POSITION_INT from the autopilot, dated by the
endpoint's receive time; the streams are asked for (MAV_CMD_SET_MESSAGE_INTERVAL, at
`TELEMETRY_INTERVALS_US`) each time the preflight passes, so again after an autopilot reboot
(ArduPilot forgets the intervals). Modes: parameter ``AS_MODE`` (ArduSub's numbers: 19 MANUAL,
0 STABILIZE, 2 DEPTH HOLD), MAV_CMD_DO_SET_MODE addressed to our component (param2 the custom
mode; DENIED with the reason as STATUSTEXT), shown in our HEARTBEAT's custom_mode. Gains:
the ``AS_*`` parameters of `AssistGains`, live. The oscillation guard (`service.assist.guard`,
thresholds ``AS_GUARD*``, live): a loop that limit-cycles drops the assists to MANUAL with
``ASSIST: <AXIS> oscillating, MANUAL`` as STATUSTEXT; trips counted per axis in the status
file's ``assist.guard``. A commanded depth in DEPTH HOLD:
SET_POSITION_TARGET_GLOBAL_INT (alt) or SET_POSITION_TARGET_LOCAL_NED (z) addressed to our
component (`service.daemon.position_target`; a refusal is counted, logged and said as
STATUSTEXT, rate-limited). What the assists learn in flight (`service.assist.coupling`: the
horizontals' arm, the reverse thrust's error in yaw) is kept in ``AS_LRN_ARM`` and
``AS_LRN_BAL``, written at most every 10 s and when the assists disengage, and seeds them at the
next start: a vehicle that has flown once starts its next flight with what it learned. See
``docs/assist.md``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping
from typing import Any

from allocator import Allocation, Allocator, Vehicle
from mavlink_bridge import Clock, mavlink2
from mavlink_bridge.ratelimit import RateLimiter
from service.assist import (
    NO_SATURATION,
    TELEMETRY_INTERVALS_US,
    AssistController,
    AssistError,
    AssistGains,
    AssistMode,
    GuardConfig,
    ModeChange,
    PilotSticks,
    SaturationFeedback,
    VehicleEstimate,
    split_for_allocation,
    subsystem_of_dof,
)
from service.daemon.position_target import PositionTargetCounters, depth_request
from service.params.assist_params import (
    GAIN_IDS,
    GUARD_IDS,
    LEARNED_ARM_PARAM,
    LEARNED_BALANCE_PARAM,
    MODE_PARAM,
)

__all__ = ["DaemonAssists"]

_log = logging.getLogger(__name__)
_ZERO6 = (0.0,) * 6
_ACCEPTED = int(mavlink2.MAV_RESULT_ACCEPTED)
_DENIED = int(mavlink2.MAV_RESULT_DENIED)
_INFO = mavlink2.MAV_SEVERITY_INFO
_WARNING = mavlink2.MAV_SEVERITY_WARNING
_SET_MESSAGE_INTERVAL = int(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL)
_SET_MODE = int(mavlink2.MAV_CMD_DO_SET_MODE)
_INPUTS = frozenset(("ATTITUDE", "SCALED_PRESSURE2", "GLOBAL_POSITION_INT"))
_TEXT_INTERVAL_S = 2.0  # per outcome: a streamed target must not flood the ground station
# What was learned in flight goes to its parameter at most this often (the file is on an SD
# card), and only once it moved by a resolution's worth (m, fraction).
_LEARNED_SAVE_S = 10.0
_LEARNED_RESOLUTION = {LEARNED_ARM_PARAM: 0.0005, LEARNED_BALANCE_PARAM: 0.002}


class DaemonAssists:
    """The estimate, the controller and last cycle's saturation feedback."""

    def __init__(self, vehicle: Vehicle, values: Mapping[str, float],
                 notify: Callable[[int, str], None], *, clock: Clock = time.monotonic) -> None:
        """``clock`` (s): the time of the cycles, mode requests and status (the sensors' samples
        are dated by their reception, on the same clock)."""
        self.clock = clock
        self.estimate = VehicleEstimate()
        self.owners = subsystem_of_dof(vehicle)
        self.yaw_row = tuple(float(n) for n in vehicle.B[5])  # N per N of each thruster
        try:
            gains = AssistGains.from_params({k: v for k, v in values.items() if k in GAIN_IDS})
        except AssistError as exc:  # a parameter file of another release: fly on the defaults
            _log.warning("assist gains from the parameters refused (%s): defaults used", exc)
            gains = AssistGains()
        self.controller = AssistController.for_vehicle(vehicle, gains)
        try:
            guard = GuardConfig.from_params({k: v for k, v in values.items() if k in GUARD_IDS})
        except AssistError as exc:
            _log.warning("oscillation guard from the parameters refused (%s): defaults used", exc)
            guard = GuardConfig()
        self.controller.guard.configure(guard)
        self.controller.arm.seed(values.get(LEARNED_ARM_PARAM, 0.0))
        self.controller.balance.seed(values.get(LEARNED_BALANCE_PARAM, 0.0))
        self._learned_saved_s = clock()
        self._learned_kept = {name: float(values.get(name, 0.0))
                              for name in _LEARNED_RESOLUTION}
        self.feedback: SaturationFeedback = NO_SATURATION
        self.sticks = PilotSticks.from_manual_control(0, 0, 500, 0)
        self.notify = notify  # (MAV_SEVERITY, text): ThrustControl's notices, said by the daemon
        self.set_param: Callable[[str, float], None] | None = None  # registry write-back
        self.last_depth_target_m: float | None = None
        self.last_heading_target_rad: float | None = None
        self.stream_requests_sent = 0
        self.targets = PositionTargetCounters()
        self._engaged = False  # as of the last cycle
        self._texts = RateLimiter(_TEXT_INTERVAL_S)
        mode = AssistMode.from_custom_mode(int(values.get(MODE_PARAM, 19)))
        self._wanted = mode if mode is not None and mode is not AssistMode.MANUAL else None

    @property
    def mode(self) -> AssistMode:
        """The mode in force (our HEARTBEAT's custom_mode)."""
        return self.controller.mode

    # ------------------------------------------------------------------ sensing
    def on_autopilot(self, msg: Any, rx_s: float) -> bool:
        """One message of the autopilot (dated by its reception); whether it was a sensor's."""
        kind = msg.get_type()
        if kind not in _INPUTS:
            return False
        if kind == "ATTITUDE":
            self.estimate.feed_attitude(rx_s, msg.roll, msg.pitch, msg.yaw, msg.rollspeed,
                                        msg.pitchspeed, msg.yawspeed)
        elif kind == "SCALED_PRESSURE2":
            self.estimate.feed_pressure(rx_s, msg.press_abs)
        else:
            self.estimate.feed_relative_alt(rx_s, msg.relative_alt, msg.vz)
        return True

    def stream_requests(self, target_system: int, target_component: int) -> list[Any]:
        """MAV_CMD_SET_MESSAGE_INTERVAL for each stream the assists need."""
        self.stream_requests_sent += 1
        return [mavlink2.MAVLink_command_long_message(
            target_system, target_component, _SET_MESSAGE_INTERVAL, 0, float(msg_id),
            float(interval_us), 0.0, 0.0, 0.0, 0.0, 0.0)
            for msg_id, interval_us in TELEMETRY_INTERVALS_US]

    # ------------------------------------------------------------------ modes
    def request(self, mode: AssistMode, now_s: float) -> tuple[ModeChange, str]:
        """Ask for ``mode`` now; the status text comes with the next cycle's events."""
        change, text = self.controller.request_mode(mode, self.estimate.snapshot(now_s))
        if change is not ModeChange.REFUSED:
            self._sync_param()
        return change, text

    def on_command(self, msg: Any) -> int | None:
        """A COMMAND_LONG addressed to us: the result of the assists' own, None for others."""
        return self.on_set_mode(msg) if msg.command == _SET_MODE else None

    def hold_depth_for_failsafe(self, now_s: float) -> bool:
        """The pilot's input was lost: hold depth, sticks centred (`service.daemon.failsafe`);
        whether DEPTH HOLD is in force (False: no valid depth or attitude, neutral it is).

        From another mode the loops start from the sensors alone: one relaxed cycle on a zero
        pilot wrench first, so that nothing of the input that timed out (the last sticks, the
        wrench they asked for) seeds the depth loop. Already in DEPTH HOLD, its loops go on.
        """
        self.sticks = PilotSticks.from_manual_control(0, 0, 500, 0)
        if self.mode is AssistMode.DEPTH_HOLD:
            return True
        snap = self.estimate.snapshot(now_s)
        if snap.depth_m is None or snap.attitude is None:
            return False
        relaxed = self.controller.update(now_s, self.sticks, _ZERO6, snap, engaged=False)
        for text in relaxed.events:
            self.notify(_INFO, text)
        change, _ = self.request(AssistMode.DEPTH_HOLD, now_s)
        return change is not ModeChange.REFUSED

    def on_set_mode(self, msg: Any) -> int:
        """MAV_CMD_DO_SET_MODE addressed to us: param2 is the custom mode."""
        custom = msg.param2
        mode = (AssistMode.from_custom_mode(int(custom))
                if custom == custom and abs(custom) < 2**31 else None)
        if mode is None:
            self.notify(_WARNING, f"ASSIST: mode {custom:g} unknown")
            return _DENIED
        change, _ = self.request(mode, self.clock())
        return _DENIED if change is ModeChange.REFUSED else _ACCEPTED

    def on_param(self, name: str, value: float) -> None:
        """A live change of an ``AS_*`` parameter."""
        if name == MODE_PARAM:
            mode = AssistMode.from_custom_mode(int(value))
            if mode is not None and mode is not self.mode:
                change, _ = self.request(mode, self.clock())
                if change is ModeChange.REFUSED:
                    self._sync_param()
            return
        if name in _LEARNED_RESOLUTION:  # a ground station's value, or our own write-back
            self._learned_kept[name] = value
            if abs(value - self._learned()[name]) >= _LEARNED_RESOLUTION[name]:
                estimate = (self.controller.arm if name == LEARNED_ARM_PARAM
                            else self.controller.balance)
                estimate.seed(value)
            return
        if name in GUARD_IDS:
            try:
                guard = GuardConfig.from_params({name: value}, self.controller.guard.config)
            except AssistError as exc:
                self.notify(_WARNING, f"ASSIST: {name} refused: {exc}"[:50])
                return
            self.controller.guard.configure(guard)
            return
        try:
            gains = AssistGains.from_params({name: value}, self.controller.gains)
        except AssistError as exc:
            self.notify(_WARNING, f"ASSIST: {name} refused: {exc}"[:50])
            return
        self.controller.set_gains(gains)

    def on_position_target(self, msg: Any, system_id: int, component_id: int) -> bool:
        """SET_POSITION_TARGET_GLOBAL_INT / _LOCAL_NED: its z as DEPTH HOLD's target, if it
        is addressed to (``system_id``, ``component_id``) exactly; whether it was taken."""
        if (msg.target_system, msg.target_component) != (system_id, component_id):
            self.targets.not_ours += 1
            return False
        request = depth_request(msg)
        snap = self.estimate.snapshot(self.clock())
        reason, detail = request.refused, request.detail
        key = ""  # of the STATUSTEXT's rate limit: the reason's unless said
        if not reason:
            reason, detail = self._target_refusal(snap.depth_m)
        if not reason and snap.depth_m is not None:
            depth_m = request.depth_m(snap.depth_m)
            if not 0.0 <= depth_m <= self.estimate.config.depth_max_m:
                reason, detail = "bad_value", f"{depth_m:.2f} m out of range"
                key = "range"
            elif self.controller.set_depth_target(depth_m, snap):
                self.targets.accepted += 1
                self._say_once("accepted", _INFO, f"ASSIST: depth target {depth_m:.2f} m")
                return True
            else:  # the controller's own checks, the same as _target_refusal's
                reason, detail = "wrong_mode", "refused by DEPTH HOLD"
        setattr(self.targets, reason, getattr(self.targets, reason) + 1)
        self._say_once(key or reason, _WARNING, f"ASSIST: target refused: {detail}")
        return False

    def _target_refusal(self, depth_m: float | None) -> tuple[str, str]:
        """Why DEPTH HOLD cannot take a target now: (counter, reason), empty if it can."""
        if self.mode is not AssistMode.DEPTH_HOLD:
            return "wrong_mode", "not in DEPTH HOLD"
        if not self._engaged:
            return "disengaged", "disarmed or in failsafe"
        if depth_m is None:
            return "no_depth", "no depth"
        return "", ""

    def _say_once(self, key: str, severity: int, text: str) -> None:
        """Said (and logged) at most once per ``_TEXT_INTERVAL_S`` per outcome."""
        if self._texts.allow(key) is not None:
            self.notify(severity, text)

    def _learned(self) -> dict[str, float]:
        ctl = self.controller
        return {LEARNED_ARM_PARAM: ctl.arm.arm_m, LEARNED_BALANCE_PARAM: ctl.balance.balance}

    def _keep_learned(self, now_s: float) -> None:
        """What was learned in flight to its parameter (and so to the parameter file), when
        learning is on and it moved since it was kept."""
        self._learned_saved_s = now_s
        if self.set_param is None or self.controller.arm.time_constant_s <= 0.0:
            return
        for name, value in self._learned().items():
            if abs(value - self._learned_kept[name]) >= _LEARNED_RESOLUTION[name]:
                self._learned_kept[name] = value
                self.set_param(name, round(value, 4))

    def _sync_param(self) -> None:
        if self.set_param is not None:
            self.set_param(MODE_PARAM, float(int(self.mode)))

    # ------------------------------------------------------------------ the cycle
    def allocate(self, allocator: Allocator, pilot: list[float], engaged: bool,
                 neutral: Allocation) -> Allocation:
        """One assist cycle and the allocation of its result (neutral when not engaged)."""
        now_s = self.clock()
        if self._wanted is not None and self.estimate.snapshot(now_s).attitude is not None:
            wanted, self._wanted = self._wanted, None  # AS_MODE at start: once sensing runs
            self.request(wanted, now_s)
        ctl = self.controller
        out = ctl.update(now_s, self.sticks, pilot, self.estimate.snapshot(now_s),
                         self.feedback, engaged=engaged)
        if out.events:
            for text in out.events:
                warn = "refused" in text or "no " in text or "oscillating" in text
                self.notify(_WARNING if warn else _INFO, text)
            if out.mode is AssistMode.MANUAL:
                self._sync_param()  # a stale-sensor drop or an oscillation trip
        self.last_depth_target_m = out.depth_target_m
        self.last_heading_target_rad = out.heading_target_rad
        if now_s - self._learned_saved_s >= _LEARNED_SAVE_S or (self._engaged and not engaged):
            self._keep_learned(now_s)
        self._engaged = engaged
        if not engaged:
            self.feedback = NO_SATURATION
            return neutral
        if out.mode is AssistMode.MANUAL and out.tau_correction == _ZERO6:
            self.feedback = NO_SATURATION
            return allocator.allocate(pilot)
        part, prio = split_for_allocation(out.mode, pilot, out.tau_correction)
        alloc = allocator.allocate_priority(part, prio)
        self.feedback = SaturationFeedback.from_priority_allocation(alloc, part, self.owners,
                                                                   self.yaw_row)
        return alloc

    def telemetry(self) -> list[Any]:
        """NAMED_VALUE_FLOAT for the ground station: ``AS_MODE`` and, held, ``AS_DEPTH_T`` (m)."""
        t_ms = round(self.clock() * 1000.0) & 0xFFFFFFFF
        out = [mavlink2.MAVLink_named_value_float_message(t_ms, b"AS_MODE", float(int(self.mode)))]
        if self.last_depth_target_m is not None:
            out.append(mavlink2.MAVLink_named_value_float_message(
                t_ms, b"AS_DEPTH_T", float(self.last_depth_target_m)))
        return out

    def status(self) -> dict[str, Any]:
        """The status file's ``assist`` field."""
        now_s = self.clock()
        snap = self.estimate.snapshot(now_s)
        return {
            "mode": self.mode.label,
            "custom_mode": int(self.mode),
            "depth_m": snap.depth_m,
            "depth_target_m": self.last_depth_target_m,
            "heading_target_rad": self.last_heading_target_rad,
            "stream_requests": self.stream_requests_sent,
            "accepted": dict(self.estimate.accepted),
            "position_targets": self.targets.as_dict(),
            "guard": self.guard_status(now_s),
            # the horizontals' height error learned in flight (service.assist.coupling)
            "arm": {"learning": self.controller.arm.time_constant_s > 0.0,
                    "height_error_m": self.controller.arm.arm_m,
                    "samples": self.controller.arm.samples},
            # the reverse thrust's relative error in yaw, learned in flight (same module)
            "yaw_balance": {"learning": self.controller.balance.time_constant_s > 0.0,
                            "reverse_error": self.controller.balance.balance,
                            "samples": self.controller.balance.samples},
        }

    def guard_status(self, now_s: float) -> dict[str, Any]:
        """The oscillation guard: on or off, trips per axis, the trip in force (the axis, or
        None) and the last trip's axis, criterion and time (``last_age_s`` before ``now_s`` by
        the daemon's clock, ``last_time_unix`` by the wall clock)."""
        guard = self.controller.guard
        status: dict[str, Any] = {
            "enabled": guard.config.enabled,
            "trips": {axis.value: n for axis, n in guard.trips.items()},
            "tripped": None if guard.tripped is None else guard.tripped.value,
            "last_axis": None, "last_criterion": None, "last_age_s": None,
            "last_time_unix": None,
        }
        if guard.last_trip is not None:
            axis, criterion, at_s = guard.last_trip
            age_s = max(now_s - at_s, 0.0)
            status.update(last_axis=axis.value, last_criterion=criterion.value,
                          last_age_s=age_s, last_time_unix=time.time() - age_s)
        return status
