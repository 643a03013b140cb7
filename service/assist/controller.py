"""The pilot assists: mode in force, the four loops, and the wrench correction they ask for.

Each cycle the daemon calls :meth:`AssistController.update` with its clock, the pilot's sticks
and wrench, the :class:`~service.assist.sensing.EstimateSnapshot` and the previous cycle's
:class:`~service.assist.saturation.SaturationFeedback`, adds the returned ``tau_correction`` to
the pilot's wrench and allocates the sum. What each mode does, body frame as in Fossen (x
forward, y starboard, z down; wrench [X Y Z K M N]):

- MANUAL: no correction (the sticks fly the vehicle, as without assists).
- STABILIZE: roll and pitch held level (K, M; an axis whose stick is in use is left to the
  pilot), the yaw stick commands a yaw rate and the heading is held when it is centred
  (:mod:`service.assist.hold`); throttle, surge and sway stay the pilot's.
- DEPTH_HOLD: STABILIZE, and the throttle stick commands a climb rate, the depth being held when
  it is in its neutral band. The depth loop is in the world frame: its vertical force F (down
  positive) is applied along the body components of the NED down axis, R_b^n's third row
  [−sinθ, cosθ·sinφ, cosθ·cosφ] (Fossen 2011, ch. 2.2.1), after cancelling the world-vertical
  part of the pilot's surge and sway (``tilt_ff``); the pilot's own Z is replaced.

Anti-windup from the allocation: an integrator does not grow in the direction in which the
allocator could not deliver its DOF last cycle (depth: body Z, the vertical thrusters' axis;
roll K, pitch M, yaw N). A DOF no subsystem drives (pitch on the standard BlueROV2) is left
alone. Bumpless engagement: an axis taken over starts with its integral term at the command the
axis had (pilot plus correction), its target at the value reached, so a vehicle at rest sees no
step; an axis given back is released (target and integral forgotten).

Never thrash: every cycle the loops' outputs and hold errors go to the oscillation guard
(:mod:`service.assist.guard`); an axis that limit-cycles drops the mode to MANUAL, as a stale
sensor does, and only a new mode request engages the assists again.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

from allocator import Vehicle, VehicleDynamics
from service.assist.coupling import (
    STEADY_FOR_S,
    STEADY_RATE_RAD_S,
    STEADY_TILT_RAD,
    ArmEstimate,
    YawBalance,
)
from service.assist.design import (
    ATTITUDE_TIMING,
    DEPTH_TIMING,
    DEPTH_TIMING_MEASURED_RATE,
    REFERENCE_DYNAMICS,
    axis_inertias,
    gain_scales,
    measured_rate_boost,
    sensing_ratio,
)
from service.assist.errors import AssistError
from service.assist.gains import AssistGains, AxisGains
from service.assist.guard import AxisReading, GuardAxis, OscillationGuard
from service.assist.hold import HoldAxis, HoldPhase, wrap_pi
from service.assist.modes import AssistMode, ModeChange
from service.assist.pid import PidAxis, PidTerms
from service.assist.saturation import (
    NO_SATURATION,
    SaturationFeedback,
    blocked_directions,
    subsystem_of_dof,
)
from service.assist.sensing import Attitude, EstimateSnapshot
from service.assist.signals import AssistOutput, PilotSticks, shaped

__all__ = ["AssistController"]

_X, _Y, _Z, _K, _M, _N = range(6)
_DT_MAX_S = 0.1  # a longer gap between updates is integrated as this much
_ZERO6: tuple[float, ...] = (0.0,) * 6
# A large hold error (after a tug, a saturation) is closed at no more than this, whatever the
# pilot's climb rate: the loop's P term is bounded to kd times it (service.assist.pid).
_HOLD_CLOSING_RATE_M_S = 0.5
_RATIO_STEP = 0.05  # the sensing schedule is applied again when a factor moves by more


class AssistController:
    """Mode, targets and loops of the assists for one vehicle (see the module docstring)."""

    def __init__(self, gains: AssistGains | None = None, *,
                 owners: Sequence[int | None] = (0, 0, 0, 0, 0, 0),
                 dynamics: VehicleDynamics | None = None) -> None:
        """``owners``: per DOF the subsystem driving it, None if none; ``dynamics``: the
        vehicle's inertia (None: the reference BlueROV2's), to which the gains are scaled (see
        :meth:`for_vehicle`)."""
        if len(owners) != 6:
            raise AssistError(f"owners: one entry per DOF, got {len(owners)}")
        self.gains = gains or AssistGains()
        self.owners = tuple(owners)
        self.scales = gain_scales(dynamics)  # per axis, on the reference vehicle's gains
        # depth (kg), roll, pitch, yaw (kg·m²): what a deceleration fed forward is multiplied by
        self._inertias = axis_inertias(dynamics or REFERENCE_DYNAMICS)
        self._ratios = (1.0, 1.0)  # sensing schedule: attitude loops, depth loop
        g = self.gains
        self._depth = HoldAxis(PidAxis(g.depth()), angular=False, floor=g.surface_depth_m,
                               floor_rate=_HOLD_CLOSING_RATE_M_S)
        self._yaw = HoldAxis(PidAxis(g.yaw()), angular=True)
        self._roll = PidAxis(g.roll())
        self._pitch = PidAxis(g.pitch())
        self.arm = ArmEstimate(g.arm_learn_s, g.arm_max_m)  # horizontals' height error, learned
        self.balance = YawBalance(g.arm_learn_s)  # reverse thrust's error in yaw, learned
        self._apply_gains()
        self._mode = AssistMode.MANUAL
        self._pending = False  # a newly accepted mode is engaged on the next update
        self._previous_mode = AssistMode.MANUAL
        self._events: deque[str] = deque(maxlen=16)
        self._last_s: float | None = None
        self._last_total: tuple[float, ...] = _ZERO6  # pilot + correction, last cycle
        self._last_correction: tuple[float, ...] = _ZERO6
        self._levelled = (False, False)  # the roll and pitch loops ran last cycle
        self._steady_s = 0.0  # how long the vehicle has been steady (for the arm estimate)
        self._yaw_steady_s = 0.0  # how long the heading has been held steady (for the balance)
        self._held_last = False  # the heading loop held (HOLD phase) last cycle
        self._last_pilot_h = (0.0, 0.0)  # the pilot's X, Y last cycle
        self._queued_depth_m: float | None = None  # commanded before the mode was engaged
        self.guard = OscillationGuard()  # trips to MANUAL on a limit cycle (configure() it)

    @classmethod
    def for_vehicle(cls, vehicle: Vehicle, gains: AssistGains | None = None) -> AssistController:
        """A controller for ``vehicle``'s subsystems (DOFs no thruster drives are not used),
        its gains scaled to the vehicle file's ``dynamics`` (the same closed loop on a heavier
        or lighter vehicle, :func:`service.assist.design.gain_scales`)."""
        return cls(gains, owners=subsystem_of_dof(vehicle), dynamics=vehicle.dynamics)

    # -- mode ------------------------------------------------------------------------------
    @property
    def mode(self) -> AssistMode:
        """The mode in force (HEARTBEAT custom_mode = ``int(mode)``)."""
        return self._mode

    def request_mode(self, mode: AssistMode, snapshot: EstimateSnapshot) -> tuple[ModeChange, str]:
        """Ask for ``mode`` (button, parameter or MAV_CMD_DO_SET_MODE): the outcome and a status
        text (also queued in the next output's events). Refused without valid sensors."""
        mode = AssistMode(mode)
        if mode is self._mode:
            return ModeChange.UNCHANGED, f"ASSIST: already {mode.label}"
        missing = self._missing(mode, snapshot)
        if missing:
            text = f"ASSIST: {mode.label} refused: no {missing}"
            self._events.append(text)
            return ModeChange.REFUSED, text
        self.guard.reset()  # the pilot's own request: an oscillation trip no longer holds
        self._previous_mode, self._mode, self._pending = self._mode, mode, True
        text = f"ASSIST: mode {mode.label}"
        self._events.append(text)
        return ModeChange.ACCEPTED, text

    def _missing(self, mode: AssistMode, snap: EstimateSnapshot) -> str:
        if mode.needs_attitude and snap.attitude is None:
            return "attitude"
        if mode.needs_depth and snap.depth_m is None:
            return "depth"
        return ""

    def set_gains(self, gains: AssistGains) -> None:
        """New gains from now on; integral terms kept (bounded by the new limits)."""
        self.gains = gains
        self._apply_gains()
        self._depth.set_floor(gains.surface_depth_m)
        self.arm.configure(gains.arm_learn_s, gains.arm_max_m)
        self.balance.configure(gains.arm_learn_s)

    @property
    def sensing_ratios(self) -> tuple[float, float]:
        """The crossover factors in force for the attitude loops and the depth loop (1: the
        sensing designed for; less: a slower measurement, gains scheduled down)."""
        return self._ratios

    @property
    def gains_in_force(self) -> tuple[AxisGains, AxisGains, AxisGains, AxisGains]:
        """The depth, roll, pitch and yaw loops' gains as they run now (vehicle-scaled and
        scheduled)."""
        return (self._depth.pid.gains, self._roll.gains, self._pitch.gains, self._yaw.pid.gains)

    def _apply_gains(self) -> None:
        """The loops' gains: the reference vehicle's, scaled to this vehicle's inertia, then
        scheduled on the measurement's rate (``sensing_ratios``)."""
        g, f, (r_att, r_dep) = self.gains, self.scales, self._ratios
        for pid, axis in ((self._depth.pid, g.depth().scaled(f[0]).scheduled(r_dep)),
                          (self._yaw.pid, g.yaw().scaled(f[3]).scheduled(r_att)),
                          (self._roll, g.roll().scaled(f[1]).scheduled(r_att)),
                          (self._pitch, g.pitch().scaled(f[2]).scheduled(r_att))):
            pid.gains = axis
            pid.reset(pid.integrator)

    def _schedule(self, snapshot: EstimateSnapshot) -> None:
        """Follow the rate the autopilot actually streams at: the gains are scheduled again
        when a loop's factor moved by more than :data:`_RATIO_STEP`."""
        depth = (sensing_ratio(DEPTH_TIMING_MEASURED_RATE, snapshot.depth_interval_s)
                 * measured_rate_boost() if snapshot.depth_rate_measured
                 else sensing_ratio(DEPTH_TIMING, snapshot.depth_interval_s))
        ratios = (sensing_ratio(ATTITUDE_TIMING, snapshot.attitude_interval_s), depth)
        if any(abs(new - old) > _RATIO_STEP for new, old in zip(ratios, self._ratios,
                                                                strict=True)):
            for what, interval, new, old in (
                    ("ATTITUDE", snapshot.attitude_interval_s, ratios[0], self._ratios[0]),
                    ("depth and vz" if snapshot.depth_rate_measured else "depth",
                     snapshot.depth_interval_s, ratios[1], self._ratios[1])):
                if abs(new - old) > _RATIO_STEP and interval is not None:
                    self._events.append(f"ASSIST: {what} every {interval * 1000.0:.0f} ms, "
                                        f"loops at {new * 100.0:.0f}%")
            self._ratios = ratios
            self._apply_gains()

    def set_depth_target(self, depth_m: float, snapshot: EstimateSnapshot) -> bool:
        """Go to ``depth_m`` (m, down) at the pilot's climb or descent rate and hold it, in
        DEPTH_HOLD (like SET_POSITION_TARGET_GLOBAL_INT's altitude in ArduSub's ALT_HOLD);
        False in other modes or for a non-finite depth. Given before a newly accepted mode
        is engaged (the next update), it is applied right after the engagement."""
        now_m = snapshot.depth_m
        if self._mode is not AssistMode.DEPTH_HOLD or now_m is None or not math.isfinite(depth_m):
            return False
        if self._pending:
            self._queued_depth_m = float(depth_m)
            return True
        g = self.gains
        rate = g.descent_rate_max_m_s if depth_m > now_m else g.climb_rate_max_m_s
        self._depth.set_target(float(depth_m), rate, now_m)
        return True

    # -- the cycle -------------------------------------------------------------------------
    def update(self, now_s: float, sticks: PilotSticks, pilot_tau: Sequence[float],
               snapshot: EstimateSnapshot,
               feedback: SaturationFeedback = NO_SATURATION, *,
               engaged: bool = True) -> AssistOutput:
        """One cycle at ``now_s`` (the daemon's clock, s): the correction to add to
        ``pilot_tau`` (N, N·m) before allocation.

        ``engaged`` False (disarmed, failsafe, neutral output): no correction, the mode is
        kept, the loops are relaxed and take their targets afresh when engaged again, as
        ArduSub relaxes its controllers while disarmed (``ModeAlthold::run``).
        """
        dt = 0.0 if self._last_s is None else min(max(now_s - self._last_s, 0.0), _DT_MAX_S)
        self._last_s = now_s
        pilot = tuple(float(v) for v in pilot_tau)
        self._schedule(snapshot)
        self._supervise(snapshot)
        blocked = blocked_directions(feedback, self.owners)
        if not engaged and self._mode is not AssistMode.MANUAL:
            self._release_all()
            self._pending = True  # re-engage, from MANUAL's state, on the next engaged cycle
            return self._finish(pilot, _ZERO6, blocked, (False,) * 4)
        if self._mode is AssistMode.MANUAL or snapshot.attitude is None:
            if self._pending or self._previous_mode is not AssistMode.MANUAL:
                self._release_all()
            return self._finish(pilot, _ZERO6, blocked, (False,) * 4)
        if self._pending:
            self._engage(now_s, snapshot)
        att = snapshot.attitude
        g = self.gains
        corr = [0.0] * 6
        frozen = [False] * 4
        # Level: an axis whose stick is in use, or that no thruster drives, is the pilot's. The
        # moment of the horizontals' force off the file's arm is fed forward (service.assist.
        # coupling), learned from what these loops supplied while steady.
        levelling = self._levelling(sticks)
        horizontal = self._horizontal_now(pilot, feedback)
        self._learn_arm(dt, att, feedback, levelling, blocked, horizontal)
        self._levelled = levelling
        arm_ff = self.arm.feed_forward(*horizontal)
        for dof, pid, angle, rate, slot in (
                (_K, self._roll, att.roll_rad, att.p_rad_s, 1),
                (_M, self._pitch, att.pitch_rad, att.q_rad_s, 2)):
            if not levelling[slot - 1]:
                continue
            terms = pid.update(-angle, 0.0, rate, dt, blocked[dof])
            corr[dof], frozen[slot] = terms.output + arm_ff[slot - 1], terms.frozen
        # Heading: the yaw stick commands a rate, the heading is held when it is centred.
        # The reverse thrust's imbalance in yaw is fed forward the same way (YawBalance).
        if self.owners[_N] is not None:
            yaw_rate = self._yaw_rate(att)
            stick = shaped(sticks.yaw, g.yaw_band)
            rate_cmd = None if stick == 0.0 else stick * g.yaw_rate_max_rad_s
            self._learn_balance(dt, yaw_rate, feedback, blocked)
            terms = self._yaw.step(now_s, dt, att.yaw_rad, yaw_rate, rate_cmd, blocked[_N],
                                   g.yaw_settle_rad_s, g.settle_timeout_s, g.yaw_rate_max_rad_s,
                                   brake_accel=g.yaw_brake_rad_s2, inertia=self._inertias[3])
            self._held_last = self._yaw.phase is HoldPhase.HOLD
            ff = self.balance.feed_forward(feedback.reverse_yaw_nm)
            if rate_cmd is not None:
                ff += g.yaw_rate_ff_nms_rad * self.scales[3] * rate_cmd
            n_total = min(max(terms.output + ff, -g.yaw_out_max_nm), g.yaw_out_max_nm)
            corr[_N], frozen[3] = n_total - pilot[_N], terms.frozen
        if self._mode is AssistMode.DEPTH_HOLD and snapshot.depth_m is not None:
            depth_rate = snapshot.depth_rate_m_s or 0.0
            terms = self._depth_step(now_s, dt, sticks, snapshot.depth_m, depth_rate, blocked)
            down_b = self._down_b(att.roll_rad, att.pitch_rad)
            pilot_vertical = down_b[0] * pilot[_X] + down_b[1] * pilot[_Y]
            along = terms.output - g.tilt_ff * pilot_vertical
            corr[_X] += along * down_b[0]
            corr[_Y] += along * down_b[1]
            corr[_Z] += along * down_b[2] - pilot[_Z]
            frozen[0] = terms.frozen
        if self._watch(now_s, sticks, pilot, corr, att, snapshot.depth_m, blocked):
            return self._finish(pilot, _ZERO6, blocked, tuple(frozen))
        return self._finish(pilot, tuple(corr), blocked, tuple(frozen))

    # -- helpers ---------------------------------------------------------------------------
    def _levelling(self, sticks: PilotSticks) -> tuple[bool, bool]:
        """Whether the roll and the pitch loop run: a thruster drives the axis and its stick
        is centred."""
        band = self.gains.yaw_band
        return (self.owners[_K] is not None and abs(sticks.roll) <= band,
                self.owners[_M] is not None and abs(sticks.pitch) <= band)

    def _horizontal_now(self, pilot: tuple[float, ...], feedback: SaturationFeedback
                        ) -> tuple[float, float]:
        """The horizontal force this cycle will produce: the pilot's, at the fraction of it
        the allocator produced last cycle (1 unless saturated)."""
        demanded = math.hypot(*self._last_pilot_h)
        produced = math.hypot(*feedback.horizontal)
        fraction = 1.0 if demanded <= produced or demanded == 0.0 else produced / demanded
        self._last_pilot_h = (pilot[_X], pilot[_Y])
        return pilot[_X] * fraction, pilot[_Y] * fraction

    def _learn_arm(self, dt: float, att: Attitude, feedback: SaturationFeedback,
                   levelling: tuple[bool, bool], blocked: Sequence[int],
                   horizontal: tuple[float, float]) -> None:
        """Last cycle's levelling moments, once the vehicle has been steady a while, to the
        arm estimate; a change of the estimate moves from the integrators into the
        feed-forward."""
        if max(abs(att.p_rad_s), abs(att.q_rad_s)) > STEADY_RATE_RAD_S or \
                max(abs(att.roll_rad), abs(att.pitch_rad)) > STEADY_TILT_RAD:
            self._steady_s = max(self._steady_s - 2.0 * dt, 0.0)  # a lull is not steady flight
            return
        self._steady_s = min(self._steady_s + dt, STEADY_FOR_S)
        if self._steady_s < STEADY_FOR_S:
            return
        last, ran = self._last_correction, self._levelled
        k = last[_K] if ran[0] and levelling[0] and blocked[_K] == 0 else None
        m = last[_M] if ran[1] and levelling[1] and blocked[_M] == 0 else None
        x, y = feedback.horizontal
        change = self.arm.observe(dt, x, y, k, m)
        if change:
            x_now, y_now = horizontal  # what the feed-forward multiplies this cycle
            self._roll.reset(self._roll.integrator - change * y_now)
            self._pitch.reset(self._pitch.integrator + change * x_now)

    def _learn_balance(self, dt: float, yaw_rate: float, feedback: SaturationFeedback,
                       blocked: Sequence[int]) -> None:
        """Last cycle's heading moment, once the heading has been held steady a while, to the
        yaw balance; a change of it moves from the integrator into the feed-forward."""
        if not self._held_last or abs(yaw_rate) > 2.0 * STEADY_RATE_RAD_S:
            self._yaw_steady_s = max(self._yaw_steady_s - 2.0 * dt, 0.0)
            return
        self._yaw_steady_s = min(self._yaw_steady_s + dt, STEADY_FOR_S)
        if self._yaw_steady_s < STEADY_FOR_S or blocked[_N] != 0:
            return
        reverse = feedback.reverse_yaw_nm
        change = self.balance.observe(dt, reverse, self._last_total[_N])
        if change:
            self._yaw.pid.reset(self._yaw.pid.integrator - change * reverse)

    @staticmethod
    def _yaw_rate(att: Attitude) -> float:
        """Heading rate (rad/s) of body rates q, r (Euler kinematics, Fossen 2011 §2.2.1)."""
        cos_pitch = max(math.cos(att.pitch_rad), 0.1)
        return (att.q_rad_s * math.sin(att.roll_rad)
                + att.r_rad_s * math.cos(att.roll_rad)) / cos_pitch

    @staticmethod
    def _down_b(roll_rad: float, pitch_rad: float) -> tuple[float, float, float]:
        """Body components of the NED down axis (third row of R_b^n)."""
        cp = math.cos(pitch_rad)
        return (-math.sin(pitch_rad), cp * math.sin(roll_rad), cp * math.cos(roll_rad))

    def _depth_step(self, now_s: float, dt: float, sticks: PilotSticks, depth_m: float,
                    depth_rate: float, blocked: Sequence[int]) -> PidTerms:
        g = self.gains
        stick = shaped(sticks.throttle, g.throttle_band)
        rate_cmd = None
        if stick != 0.0:  # up stick: negative (rising) depth rate
            rate_cmd = -stick * (g.climb_rate_max_m_s if stick > 0.0 else g.descent_rate_max_m_s)
        return self._depth.step(now_s, dt, depth_m, depth_rate, rate_cmd, blocked[_Z],
                                g.depth_settle_m_s, g.settle_timeout_s,
                                min(g.climb_rate_max_m_s, g.descent_rate_max_m_s,
                                    _HOLD_CLOSING_RATE_M_S),
                                brake_accel=g.depth_brake_m_s2, inertia=self._inertias[0])

    def _supervise(self, snap: EstimateSnapshot) -> None:
        """Stale sensors in an assisted mode: back to MANUAL, with the reason as a status text."""
        if self._mode is AssistMode.MANUAL:
            return
        if self._mode.needs_attitude and snap.attitude is None:
            what, age = "ATTITUDE", snap.attitude_age_s
        elif self._mode.needs_depth and snap.depth_m is None:
            what, age = "depth", snap.depth_age_s
        else:
            return
        since = f" for {age:.1f} s" if math.isfinite(age) else ""
        self._events.append(f"ASSIST: no {what}{since}, MANUAL")
        self._previous_mode, self._mode, self._pending = self._mode, AssistMode.MANUAL, True

    def _watch(self, now_s: float, sticks: PilotSticks, pilot: tuple[float, ...],
               corr: Sequence[float], att: Attitude, depth_m: float | None,
               blocked: Sequence[int]) -> bool:
        """This cycle's loops to the oscillation guard; on a trip back to MANUAL (as on a stale
        sensor) with the axis as a status text. Whether it tripped."""
        g = self.gains
        readings: dict[GuardAxis, AxisReading] = {}
        for axis, dof, stick, angle, bound in (
                (GuardAxis.ROLL, _K, sticks.roll, att.roll_rad, g.roll_out_max_nm),
                (GuardAxis.PITCH, _M, sticks.pitch, att.pitch_rad, g.pitch_out_max_nm)):
            if self.owners[dof] is not None and abs(stick) <= g.yaw_band:  # the loop ran
                readings[axis] = AxisReading(corr[dof], bound, blocked[dof], -angle)
        if self.owners[_N] is not None:  # the heading loop's moment is the whole N
            readings[GuardAxis.YAW] = AxisReading(
                pilot[_N] + corr[_N], g.yaw_out_max_nm, blocked[_N],
                self._held_error(self._yaw, att.yaw_rad), shaped(sticks.yaw, g.yaw_band))
        if self._mode is AssistMode.DEPTH_HOLD and depth_m is not None:
            # the depth loop's vertical force: the total body force along the down axis
            down_b = self._down_b(att.roll_rad, att.pitch_rad)
            force = sum(d * (p + c) for d, p, c in zip(down_b, pilot[:3], corr[:3], strict=True))
            readings[GuardAxis.DEPTH] = AxisReading(
                force, g.depth_out_max_n, blocked[_Z], self._held_error(self._depth, depth_m),
                shaped(sticks.throttle, g.throttle_band))
        tripped = self.guard.update(now_s, readings)
        if tripped is None:
            return False
        self._events.append(f"ASSIST: {tripped.label} oscillating, MANUAL")
        self._previous_mode, self._mode, self._pending = self._mode, AssistMode.MANUAL, True
        return True

    @staticmethod
    def _held_error(axis: HoldAxis, value: float) -> float | None:
        """The error to a steady held reference; None while the stick is in use, settling or
        a commanded target is on its way."""
        if axis.phase is not HoldPhase.HOLD or axis.target is None or axis.target != axis.goal:
            return None
        return wrap_pi(axis.target - value) if axis.angular else axis.target - value

    def _engage(self, now_s: float, snap: EstimateSnapshot) -> None:
        """Capture targets and seed integral terms of the axes the new mode takes over."""
        self._pending = False
        att = snap.attitude
        assert att is not None  # request_mode and _supervise saw to it
        g = self.gains
        last = self._last_total
        if self._previous_mode is AssistMode.MANUAL:
            # The pilot's yaw torque is no steady load (0 with the stick centred): seed 0.
            self._roll.reset(last[_K])
            self._pitch.reset(last[_M])
            self._yaw.engage(now_s, att.yaw_rad, self._yaw_rate(att), 0.0, g.yaw_settle_rad_s)
        if self._mode is AssistMode.DEPTH_HOLD and snap.depth_m is not None:
            rate = snap.depth_rate_m_s or 0.0
            seed = 0.0
            if abs(rate) <= g.depth_settle_m_s:
                # At rest the vertical force in force is the load (buoyancy, a tether): keep it.
                # After engagement that force is I + (1 − tilt_ff)·(pilot's horizontal part).
                down_b = self._down_b(att.roll_rad, att.pitch_rad)
                vertical = sum(d * f for d, f in zip(down_b, last[:3], strict=True))
                pilot = [t - c for t, c in zip(last, self._last_correction, strict=True)]
                horizontal = down_b[0] * pilot[_X] + down_b[1] * pilot[_Y]
                seed = vertical - (1.0 - g.tilt_ff) * horizontal
            self._depth.engage(now_s, snap.depth_m, rate, seed, g.depth_settle_m_s)
            queued, self._queued_depth_m = self._queued_depth_m, None
            if queued is not None:
                self.set_depth_target(queued, snap)
        elif self._depth.target is not None:
            self._depth.release()

    def _release_all(self) -> None:
        self._pending = False
        self._queued_depth_m = None
        self._previous_mode = AssistMode.MANUAL
        self._depth.release()
        self._yaw.release()
        self._roll.reset(0.0)
        self._pitch.reset(0.0)

    def _finish(self, pilot: tuple[float, ...], corr: tuple[float, ...],
                blocked: tuple[int, ...], frozen: tuple[bool, ...]) -> AssistOutput:
        if corr is _ZERO6:  # no loop acted this cycle
            self._levelled = (False, False)
            self._held_last = False
        self._last_correction = corr
        self._last_total = tuple(p + c for p, c in zip(pilot, corr, strict=True))
        events = tuple(self._events)
        self._events.clear()
        hold = self._mode is not AssistMode.MANUAL
        return AssistOutput(
            mode=self._mode,
            tau_correction=corr,
            events=events,
            depth_target_m=self._depth.goal if hold and self._depth.phase is HoldPhase.HOLD
            else None,
            heading_target_rad=self._yaw.goal if hold and self._yaw.phase is HoldPhase.HOLD
            else None,
            integrators=(self._depth.pid.integrator, self._roll.integrator,
                         self._pitch.integrator, self._yaw.pid.integrator),
            frozen=(frozen[0], frozen[1], frozen[2], frozen[3]),
            blocked=blocked,
            guard_tripped=self.guard.tripped,
        )
