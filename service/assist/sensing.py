"""The vehicle's attitude and depth as the autopilot reports them, checked, timed and filtered.

Fed with plain values from the autopilot's own telemetry (the daemon decodes the messages):

- ``ATTITUDE`` (ArduSub stream group EXTRA1, ``SRn_EXTRA1`` default 10 Hz): roll, pitch, yaw
  (rad, yaw in (-pi, pi]) and body rates p, q, r (rad/s).
- ``SCALED_PRESSURE2`` (group RAW_SENSORS, ``SRn_RAW_SENS`` default 2 Hz): ``press_abs`` (hPa) of
  the second barometer, which on a BlueROV2 is the external pressure sensor (Bar30/Bar02).
  Depth = (p − p_surface) / (rho·g), as ArduSub computes it with rho = 1000·``BARO_SPEC_GRAV``.
- ``GLOBAL_POSITION_INT`` (group POSITION, ``SRn_POSITION`` default 3 Hz): ``relative_alt`` (mm,
  up) is ArduSub's ``Sub::get_alt_rel()``, the EKF's height above home: depth = −relative_alt.
  ArduSub sends 0 when it has no depth sensor, so feed it only when the autopilot reports one.

The daemon should ask for ATTITUDE at 50 Hz and SCALED_PRESSURE2 at 25 Hz with
MAV_CMD_SET_MESSAGE_INTERVAL (``docs/assist.md``); the default rates are too slow for the loops.

Each sample carries the daemon's own clock (``time_s``, monotonic seconds at reception), never
the autopilot's boot time, so staleness is judged on the clock the loops run on. A sample that
is not finite, out of range, out of order or an impossible jump is rejected and counted. Depth
comes from the pressure sensor while it is fresh, else from the relative altitude shifted by
the offset learnt while both were fresh (no jump when one source drops out), and an alpha-beta
tracker (Kalata 1984, critically damped beta = alpha²/(2 − alpha)) gives depth and its rate.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from service.assist.errors import AssistError

__all__ = ["TELEMETRY_INTERVALS_US", "Attitude", "DepthSource", "EstimateSnapshot", "SensingConfig",
           "VehicleEstimate"]

#: What to ask the autopilot for, as (MAVLink message id, interval in µs) for
#: MAV_CMD_SET_MESSAGE_INTERVAL: ATTITUDE (30) at 50 Hz, GLOBAL_POSITION_INT (33) at 25 Hz (the
#: EKF depth ArduSub's own depth hold flies on), SCALED_PRESSURE2 (137) at 5 Hz as the stand-in.
#: ArduSub's defaults (SRn_EXTRA1 10 Hz, SRn_POSITION 3 Hz, SRn_RAW_SENS 2 Hz) are too slow.
TELEMETRY_INTERVALS_US: tuple[tuple[int, int], ...] = ((30, 20_000), (33, 40_000), (137, 200_000))

_INTERVAL_GAIN = 0.1  # running mean of the sample intervals, about ten samples
_REREFERENCE_SAMPLES = 3  # samples in a row at a new level: relative_alt's reference moved
_ANGLE_SLACK_RAD = 1e-3  # float32 on the wire: a yaw of pi may read a hair above it


@dataclass(frozen=True)
class SensingConfig:
    """Conversion constants, plausibility bounds and the staleness limit."""

    stale_timeout_s: float = 0.5  # no fresh sample this long: the source is not valid
    water_density_kg_m3: float = 1000.0  # ArduSub: 1000 · BARO_SPEC_GRAV (default 1.0)
    g_m_s2: float = 9.80665
    surface_pressure_hpa: float = 1013.25  # what the external sensor reads at the surface
    depth_min_m: float = -2.0
    depth_max_m: float = 300.0
    body_rate_max_rad_s: float = 35.0  # 2000 °/s, a gyro's full scale
    depth_rate_max_m_s: float = 10.0  # faster depth changes are sensor faults
    tracker_time_constant_s: float = 0.04  # alpha = 1 − exp(−dt/T) per sample (beta follows)
    offset_gain: float = 0.1  # low-pass of the offset between the two depth sources
    # True: the autopilot's EKF depth (GLOBAL_POSITION_INT relative_alt) leads and the pressure
    # sensor stands in for it; False: the pressure sensor (SCALED_PRESSURE2) leads.
    prefer_relative_alt: bool = True

    def __post_init__(self) -> None:
        for name in ("stale_timeout_s", "water_density_kg_m3", "g_m_s2", "surface_pressure_hpa",
                     "body_rate_max_rad_s", "depth_rate_max_m_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise AssistError(f"sensing {name}: must be finite and > 0, got {value!r}")
        if not (self.tracker_time_constant_s >= 0.0 and 0.0 < self.offset_gain <= 1.0):
            raise AssistError("sensing tracker_time_constant_s: must be >= 0, offset_gain in "
                              "(0, 1]")
        if not self.depth_min_m < self.depth_max_m:
            raise AssistError("sensing depth_min_m: must be below depth_max_m")


class DepthSource(enum.Enum):
    """Where the depth in force comes from."""

    PRESSURE = "SCALED_PRESSURE2"
    RELATIVE_ALT = "GLOBAL_POSITION_INT"


@dataclass(frozen=True)
class Attitude:
    """One ATTITUDE sample: Euler angles (rad), body rates (rad/s), reception time (s)."""

    time_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    p_rad_s: float
    q_rad_s: float
    r_rad_s: float


@dataclass(frozen=True)
class EstimateSnapshot:
    """What the loops may use at ``time_s``: a field is None when its source is not valid.

    ``attitude`` is the last sample carried forward to ``time_s`` with its own rates (its
    ``time_s`` is then the snapshot's), ``depth_m`` the tracker's prediction for ``time_s``:
    the loops run on values for now, not for when the message happened to arrive.
    """

    time_s: float
    attitude: Attitude | None
    attitude_age_s: float  # inf before the first sample
    depth_m: float | None  # positive down
    depth_rate_m_s: float | None  # positive descending
    depth_age_s: float
    depth_source: DepthSource | None
    # The mean interval between the samples the loops get (s; None before two arrived): the
    # loops' gains are scheduled on it (service.assist.design.sensing_ratio).
    attitude_interval_s: float | None = None
    depth_interval_s: float | None = None
    # The depth rate is the autopilot's own (GLOBAL_POSITION_INT vz, its EKF's vertical speed,
    # no filter of ours) rather than the tracker's differentiated depth.
    depth_rate_measured: bool = False


def _predicted(att: Attitude, now_s: float) -> Attitude:
    """The angles carried forward to ``now_s`` with the sample's rates (Euler kinematics)."""
    dt = now_s - att.time_s
    sr, cr = math.sin(att.roll_rad), math.cos(att.roll_rad)
    cp = max(math.cos(att.pitch_rad), 0.1)
    roll_rate = att.p_rad_s + (att.q_rad_s * sr + att.r_rad_s * cr) * math.tan(att.pitch_rad)
    pitch_rate = att.q_rad_s * cr - att.r_rad_s * sr
    yaw_rate = (att.q_rad_s * sr + att.r_rad_s * cr) / cp
    yaw = math.remainder(att.yaw_rad + yaw_rate * dt, 2.0 * math.pi)
    return Attitude(now_s, att.roll_rad + roll_rate * dt, att.pitch_rad + pitch_rate * dt,
                    math.pi if yaw == -math.pi else yaw, att.p_rad_s, att.q_rad_s, att.r_rad_s)


def _mean_interval(mean_s: float | None, interval_s: float) -> float | None:
    """Running mean of the sample interval (s), over about the last ten samples; a gap longer
    than a second (a source that paused) is not an interval of the stream."""
    if not 0.0 <= interval_s <= 1.0:
        return mean_s
    return interval_s if mean_s is None else mean_s + _INTERVAL_GAIN * (interval_s - mean_s)


# GLOBAL_POSITION_INT's vz is used as the depth rate while its mean disagreement with the
# tracker's rate (an exponential mean over about 25 samples, 1 s at 25 Hz) is at most this;
# once dropped, again when it is back within half of it.
_VZ_GAP_GAIN = 0.04
_VZ_GAP_MAX_M_S = 0.15


class _Tracker:
    """Alpha-beta tracker of depth (m) and depth rate (m/s) on irregular samples.

    The gains follow the sample interval (alpha = 1 − exp(−dt/T)), so the tracker responds in
    the same time whatever rate the autopilot streams at.
    """

    def __init__(self, time_constant_s: float) -> None:
        self.time_constant_s = time_constant_s
        self.time_s = -math.inf
        self.depth_m = 0.0
        self.rate_m_s = 0.0

    def predict(self, time_s: float) -> float:
        return self.depth_m + self.rate_m_s * (time_s - self.time_s)

    def update(self, time_s: float, depth_m: float, restart: bool) -> None:
        dt = time_s - self.time_s
        if restart or dt <= 0.0:
            self.depth_m, self.rate_m_s = depth_m, 0.0
        else:
            tc = self.time_constant_s
            alpha = 1.0 if tc == 0.0 else 1.0 - math.exp(-dt / tc)
            beta = alpha * alpha / (2.0 - alpha)
            predicted = self.predict(time_s)
            residual = depth_m - predicted
            self.depth_m = predicted + alpha * residual
            self.rate_m_s += beta * residual / dt
        self.time_s = time_s


class VehicleEstimate:
    """Latest attitude and depth, with counts of accepted and rejected samples per message."""

    def __init__(self, config: SensingConfig | None = None) -> None:
        self.config = config or SensingConfig()
        self.surface_pressure_hpa = self.config.surface_pressure_hpa
        self._attitude: Attitude | None = None
        self._tracker = _Tracker(self.config.tracker_time_constant_s)
        self._source: DepthSource | None = None
        self._last: dict[DepthSource, tuple[float, float]] = {}  # source -> (time_s, depth_m)
        self._offset_m: float | None = None  # pressure depth − relative-altitude depth
        self._reference_shift_m = 0.0  # added to relative_alt's depth since a new reference
        self._candidate: tuple[float, int] | None = None  # a step's level and its samples
        self.rereferenced = 0  # new references of relative_alt taken (home or origin moved)
        self._attitude_interval_s: float | None = None
        self._depth_interval_s: float | None = None
        self._vz: tuple[float, float] | None = None  # (time_s, m/s down) with relative_alt
        self._vz_gap_m_s = 0.0  # mean |vz − the tracker's rate| (see feed_relative_alt)
        self._vz_trusted = True
        self.accepted: dict[str, int] = {"ATTITUDE": 0, "SCALED_PRESSURE2": 0,
                                         "GLOBAL_POSITION_INT": 0}
        self.rejected: dict[str, int] = dict.fromkeys(self.accepted, 0)

    # -- feeding --------------------------------------------------------------------------
    def feed_attitude(self, time_s: float, roll_rad: float, pitch_rad: float, yaw_rad: float,
                      p_rad_s: float, q_rad_s: float, r_rad_s: float) -> bool:
        """One ATTITUDE; returns whether it was accepted."""
        values = (time_s, roll_rad, pitch_rad, yaw_rad, p_rad_s, q_rad_s, r_rad_s)
        rate_max = self.config.body_rate_max_rad_s
        ok = (all(math.isfinite(v) for v in values)
              and abs(roll_rad) <= math.pi + _ANGLE_SLACK_RAD
              and abs(pitch_rad) <= 0.5 * math.pi + _ANGLE_SLACK_RAD
              and abs(yaw_rad) <= math.pi + _ANGLE_SLACK_RAD
              and max(abs(p_rad_s), abs(q_rad_s), abs(r_rad_s)) <= rate_max
              and (self._attitude is None or time_s >= self._attitude.time_s))
        if not ok:
            self.rejected["ATTITUDE"] += 1
            return False
        if self._attitude is not None:
            self._attitude_interval_s = _mean_interval(
                self._attitude_interval_s, time_s - self._attitude.time_s)
        self._attitude = Attitude(*values)
        self.accepted["ATTITUDE"] += 1
        return True

    def feed_pressure(self, time_s: float, press_abs_hpa: float) -> bool:
        """One SCALED_PRESSURE2 (external sensor); returns whether it was accepted."""
        cfg = self.config
        depth = (press_abs_hpa - self.surface_pressure_hpa) * 100.0 / (
            cfg.water_density_kg_m3 * cfg.g_m_s2)
        return self._feed_depth(DepthSource.PRESSURE, time_s, depth)

    def feed_relative_alt(self, time_s: float, relative_alt_mm: float,
                          vz_cm_s: float | None = None) -> bool:
        """One GLOBAL_POSITION_INT ``relative_alt`` (mm, up) and ``vz`` (cm/s, down: the EKF's
        vertical speed, the depth rate while this message leads the depth); returns whether
        the depth was accepted. A vz that is not finite or faster than any vehicle is left out.

        ``relative_alt`` is the EKF's height above home: when the autopilot moves home or its
        EKF origin (ArduSub does once a GPS fix sets the origin), every later sample steps by
        the same offset. A step no vehicle can make that the next samples confirm
        (:data:`_REREFERENCE_SAMPLES` in a row, agreeing within 0.1 m plus the fastest depth
        rate) is taken as such a new reference: the depth goes on from where it was, the shift
        is kept and counted in ``rereferenced``. A lone step is a glitch and is rejected.
        """
        if not (math.isfinite(time_s) and math.isfinite(relative_alt_mm)):
            self.rejected[DepthSource.RELATIVE_ALT.value] += 1
            return False
        raw = -relative_alt_mm / 1000.0
        depth = raw + self._reference_shift_m
        previous = self._last.get(DepthSource.RELATIVE_ALT)
        cfg = self.config
        if previous is not None and 0.0 <= time_s - previous[0] <= cfg.stale_timeout_s:
            reach = cfg.depth_rate_max_m_s * max(time_s - previous[0], 0.02)
            if abs(depth - previous[1]) > reach:
                if self._candidate is not None and abs(raw - self._candidate[0]) <= 0.1 + reach:
                    self._candidate = (raw, self._candidate[1] + 1)
                else:
                    self._candidate = (raw, 1)
                if self._candidate[1] >= _REREFERENCE_SAMPLES:
                    # Go on from where the tracker has the vehicle now (its rate included).
                    now_m = self._tracker.predict(time_s) if self._source is not None else (
                        previous[1])
                    self._reference_shift_m = now_m - raw
                    self._candidate = None
                    self.rereferenced += 1
                    depth = now_m
            else:
                self._candidate = None
        accepted = self._feed_depth(DepthSource.RELATIVE_ALT, time_s, depth)
        vz = None if vz_cm_s is None else vz_cm_s / 100.0
        self._vz = ((time_s, vz) if accepted and self._source is DepthSource.RELATIVE_ALT
                    and vz is not None and abs(vz) <= cfg.depth_rate_max_m_s else None)
        if self._vz is not None:
            # vz must agree with the depth's own rate: one that does not (an autopilot that
            # sends 0, a frame mix-up) is not used while the mean disagreement is large.
            gap = abs(self._vz[1] - self._tracker.rate_m_s)
            self._vz_gap_m_s += _VZ_GAP_GAIN * (gap - self._vz_gap_m_s)
            # with hysteresis, so that the depth loop's gains do not flap at the bound
            limit = _VZ_GAP_MAX_M_S if self._vz_trusted else 0.5 * _VZ_GAP_MAX_M_S
            self._vz_trusted = self._vz_gap_m_s <= limit
        return accepted

    def set_surface_pressure(self, press_abs_hpa: float) -> None:
        """Take ``press_abs_hpa`` as the surface reading (e.g. sampled at the surface)."""
        if not (math.isfinite(press_abs_hpa) and press_abs_hpa > 0.0):
            raise AssistError(f"surface pressure: must be finite and > 0, got {press_abs_hpa!r}")
        self.surface_pressure_hpa = float(press_abs_hpa)

    def _feed_depth(self, source: DepthSource, time_s: float, depth_m: float) -> bool:
        cfg = self.config
        name = source.value
        previous = self._last.get(source)
        ok = (math.isfinite(time_s) and math.isfinite(depth_m)
              and cfg.depth_min_m <= depth_m <= cfg.depth_max_m
              and (previous is None or time_s >= previous[0]))
        if ok and previous is not None and time_s - previous[0] <= cfg.stale_timeout_s:
            # A step no vehicle can make between two samples is a sensor glitch.
            ok = abs(depth_m - previous[1]) <= cfg.depth_rate_max_m_s * max(
                time_s - previous[0], 0.02)
        if not ok:
            self.rejected[name] += 1
            return False
        self.accepted[name] += 1
        self._last[source] = (time_s, depth_m)
        lead, stand_in = ((DepthSource.RELATIVE_ALT, DepthSource.PRESSURE)
                          if cfg.prefer_relative_alt
                          else (DepthSource.PRESSURE, DepthSource.RELATIVE_ALT))
        if source is stand_in:
            # Hand over after half the staleness limit, so depth never lapses in between.
            if self._fresh(lead, time_s, 0.5 * cfg.stale_timeout_s):
                gap = self._tracker.predict(time_s) - depth_m
                self._offset_m = gap if self._offset_m is None else (
                    self._offset_m + cfg.offset_gain * (gap - self._offset_m))
                return True  # the leading source feeds the tracker
            depth_m += self._offset_m or 0.0
        restart = self._source is None or not self._fresh_tracker(time_s)
        if not restart:
            self._depth_interval_s = _mean_interval(self._depth_interval_s,
                                                    time_s - self._tracker.time_s)
        self._tracker.update(time_s, depth_m, restart)
        self._source = source
        return True

    # -- reading --------------------------------------------------------------------------
    def _fresh(self, source: DepthSource, now_s: float, limit_s: float) -> bool:
        last = self._last.get(source)
        return last is not None and now_s - last[0] <= limit_s

    def _fresh_tracker(self, now_s: float) -> bool:
        return now_s - self._tracker.time_s <= self.config.stale_timeout_s

    def snapshot(self, now_s: float) -> EstimateSnapshot:
        """The valid values at ``now_s`` (depth predicted to ``now_s`` from its last sample)."""
        timeout = self.config.stale_timeout_s
        att = self._attitude
        att_age = math.inf if att is None else now_s - att.time_s
        depth_age = now_s - self._tracker.time_s if self._source is not None else math.inf
        depth_ok = depth_age <= timeout
        if att is not None and 0.0 < att_age <= timeout:
            att = _predicted(att, now_s)
        vz = self._vz
        measured = (vz is not None and self._source is DepthSource.RELATIVE_ALT
                    and vz[0] == self._tracker.time_s and self._vz_trusted)
        return EstimateSnapshot(
            time_s=now_s,
            attitude=att if att_age <= timeout else None,
            attitude_age_s=att_age,
            depth_m=self._tracker.predict(now_s) if depth_ok else None,
            depth_rate_m_s=None if not depth_ok else vz[1] if vz is not None and measured
            else self._tracker.rate_m_s,
            depth_age_s=depth_age,
            depth_source=self._source if depth_ok else None,
            attitude_interval_s=self._attitude_interval_s,
            depth_interval_s=self._depth_interval_s,
            depth_rate_measured=measured and depth_ok,
        )
