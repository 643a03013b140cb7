"""Gains and stick shaping of the pilot assists: one frozen dataclass, validated, as parameters.

Units are in every field name: ``_n_m`` N per m, ``_n_ms`` N per (m·s), ``_ns_m`` N·s per m,
``_nm_rad`` N·m per rad, ``_nm_rads`` N·m per (rad·s), ``_nms_rad`` N·m·s per rad. The loops
produce forces and moments directly (our allocator takes a wrench), so the gains are in SI
wrench units, unlike ArduSub's, which produce normalised motor commands; ``docs/assist.md``
compares the two.

The loop gains are designed, not fitted: :func:`service.assist.design.reference_design` applied
to the standard BlueROV2's dynamics at the nominal sensing (ATTITUDE 50 Hz, depth 25 Hz, 5 ms
latency, 50 Hz output), rounded to three figures (a test keeps them equal). They are the gains
of that reference vehicle; the controller multiplies them by
:func:`~service.assist.design.gain_scales` for a vehicle file with other ``dynamics``. Margins
and the figures measured with them: ``docs/assist.md`` §2 and §4.

``PARAM_IDS`` names each gain as a MAVLink parameter (at most 16 characters) so the daemon can
expose them; :meth:`AssistGains.from_params` builds a validated set from such values.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

from service.assist.errors import AssistError

__all__ = ["PARAM_IDS", "AssistGains", "AxisGains"]


@dataclass(frozen=True)
class AxisGains:
    """One PI-D loop, in the units of the axis it serves (see :class:`AssistGains`)."""

    kp: float
    ki: float
    kd: float
    i_max: float  # bound of the integral term, output units
    out_max: float  # bound of the loop's output, output units

    def scaled(self, factor: float) -> AxisGains:
        """kp, ki, kd times ``factor`` (a vehicle with ``factor`` times the inertia, see
        :func:`service.assist.design.gain_scales`); the bounds are thrust, not scaled."""
        return AxisGains(self.kp * factor, self.ki * factor, self.kd * factor, self.i_max,
                         self.out_max)

    def scheduled(self, ratio: float) -> AxisGains:
        """The same loop with its crossover times ``ratio`` (<= 1, a slower measurement, see
        :func:`service.assist.design.sensing_ratio`): kd × r, kp × r², ki × r³."""
        return AxisGains(self.kp * ratio**2, self.ki * ratio**3, self.kd * ratio, self.i_max,
                         self.out_max)


@dataclass(frozen=True)
class AssistGains:
    """Every tunable number of the assists, with the tuned defaults."""

    # Depth, world frame, output a vertical force (positive down). ArduSub: PSC_POSZ_P 3.0 (1/s),
    # PSC_VELZ_P 8.0 (1/s), PSC_ACCZ_P 0.5, PSC_ACCZ_I 0.1 on a normalised throttle.
    depth_kp_n_m: float = 130.4
    depth_ki_n_ms: float = 75.8
    depth_kd_ns_m: float = 112.2
    depth_i_max_n: float = 40.0
    depth_out_max_n: float = 100.0
    # Roll and pitch, level at 0, output body moments K and M. ArduSub: ATC_ANG_RLL_P 6.0 (1/s)
    # then ATC_RAT_RLL_P 0.135, _I 0.09, _D 0.0036 on a normalised motor output.
    roll_kp_nm_rad: float = 4.83
    roll_ki_nm_rads: float = 4.57
    roll_kd_nms_rad: float = 2.55
    roll_i_max_nm: float = 8.0
    roll_out_max_nm: float = 8.0
    pitch_kp_nm_rad: float = 3.93
    pitch_ki_nm_rads: float = 3.72
    pitch_kd_nms_rad: float = 2.07
    pitch_i_max_nm: float = 8.0
    pitch_out_max_nm: float = 8.0
    # Heading, output body moment N. ArduSub: ATC_ANG_YAW_P 6.0, ATC_RAT_YAW_P 0.18, _I 0.018.
    yaw_kp_nm_rad: float = 6.37
    yaw_ki_nm_rads: float = 6.03
    yaw_kd_nms_rad: float = 3.36
    yaw_i_max_nm: float = 15.0
    yaw_out_max_nm: float = 15.0
    yaw_rate_ff_nms_rad: float = 1.0  # feed-forward of the commanded yaw rate
    # Sticks. ArduSub: PILOT_SPEED_UP 100 cm/s, PILOT_SPEED_DN 0 (= up), THR_DZ 100 of 0..1000
    # scaled by the pilot gain (JS_GAIN_DEFAULT 0.5): a band of ±0.1 of the half range.
    climb_rate_max_m_s: float = 1.0
    descent_rate_max_m_s: float = 1.0
    yaw_rate_max_rad_s: float = math.radians(45.0)
    # The stop after a stick returns: a reference decelerating at this, the axis's inertia times
    # it fed forward (ArduSub: PILOT_ACCEL_Z 100 cm/s²); 0 brakes on the derivative term alone.
    depth_brake_m_s2: float = 1.0
    yaw_brake_rad_s2: float = 8.0
    # No depth target shallower than this (m): ArduSub's SURFACE_DEPTH, -10 cm, so the hold does
    # not fight the half-submerged buoyancy at the surface.
    surface_depth_m: float = 0.1
    throttle_band: float = 0.1  # |throttle| within this fraction of half travel: hold depth
    yaw_band: float = 0.05  # |yaw stick| within this: hold heading (also roll, pitch sticks)
    # Hold capture after the stick returns: once the rate is below these, or after the timeout
    # (ArduSub waits a fixed 250 ms before it captures the heading, mode_althold.cpp).
    depth_settle_m_s: float = 0.05
    yaw_settle_rad_s: float = math.radians(3.0)
    settle_timeout_s: float = 1.0
    # 1: cancel the world-vertical part of the pilot's surge and sway force when tilted.
    tilt_ff: float = 1.0
    # The horizontal thrusters' height error, learned in flight and fed forward to roll and
    # pitch (service.assist.coupling): the forgetting horizon (0: off) and the largest believed.
    arm_learn_s: float = 30.0
    arm_max_m: float = 0.12

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise AssistError(f"assist gain {f.name}: must be a number, got {value!r}")
            if not math.isfinite(value) or value < 0.0:
                raise AssistError(f"assist gain {f.name}: must be finite and >= 0, got {value!r}")
        for name in ("throttle_band", "yaw_band"):
            if getattr(self, name) >= 0.9:
                raise AssistError(f"assist gain {name}: must be < 0.9, got {getattr(self, name)!r}")
        if self.tilt_ff > 1.0:
            raise AssistError(f"assist gain tilt_ff: must be <= 1, got {self.tilt_ff!r}")
        for name in ("settle_timeout_s", "yaw_rate_max_rad_s", "climb_rate_max_m_s",
                     "descent_rate_max_m_s"):
            if getattr(self, name) <= 0.0:
                raise AssistError(f"assist gain {name}: must be > 0, got {getattr(self, name)!r}")

    def depth(self) -> AxisGains:
        """The depth loop (N, N/m, N·s/m)."""
        return AxisGains(self.depth_kp_n_m, self.depth_ki_n_ms, self.depth_kd_ns_m,
                         self.depth_i_max_n, self.depth_out_max_n)

    def roll(self) -> AxisGains:
        """The roll loop (N·m per rad)."""
        return AxisGains(self.roll_kp_nm_rad, self.roll_ki_nm_rads, self.roll_kd_nms_rad,
                         self.roll_i_max_nm, self.roll_out_max_nm)

    def pitch(self) -> AxisGains:
        """The pitch loop (N·m per rad)."""
        return AxisGains(self.pitch_kp_nm_rad, self.pitch_ki_nm_rads, self.pitch_kd_nms_rad,
                         self.pitch_i_max_nm, self.pitch_out_max_nm)

    def yaw(self) -> AxisGains:
        """The heading loop (N·m per rad)."""
        return AxisGains(self.yaw_kp_nm_rad, self.yaw_ki_nm_rads, self.yaw_kd_nms_rad,
                         self.yaw_i_max_nm, self.yaw_out_max_nm)

    def params(self) -> dict[str, float]:
        """The gains as MAVLink parameter values, keyed by :data:`PARAM_IDS`."""
        return {PARAM_IDS[f.name]: float(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_params(cls, values: Mapping[str, float], base: AssistGains | None = None
                    ) -> AssistGains:
        """``base`` (default: the defaults) with the parameters in ``values`` replaced.

        Raises :class:`AssistError` for an unknown parameter id or an invalid value.
        """
        by_param = {p: name for name, p in PARAM_IDS.items()}
        changes: dict[str, float] = {}
        for param_id, value in values.items():
            name = by_param.get(param_id)
            if name is None:
                raise AssistError(f"assist parameter {param_id!r}: unknown")
            changes[name] = float(value)
        return dataclasses.replace(base or cls(), **changes)


#: MAVLink parameter id (<= 16 characters, REAL32) of each gain.
PARAM_IDS: dict[str, str] = {
    "depth_kp_n_m": "AS_DEP_KP", "depth_ki_n_ms": "AS_DEP_KI", "depth_kd_ns_m": "AS_DEP_KD",
    "depth_i_max_n": "AS_DEP_IMAX", "depth_out_max_n": "AS_DEP_MAX",
    "roll_kp_nm_rad": "AS_RLL_KP", "roll_ki_nm_rads": "AS_RLL_KI", "roll_kd_nms_rad": "AS_RLL_KD",
    "roll_i_max_nm": "AS_RLL_IMAX", "roll_out_max_nm": "AS_RLL_MAX",
    "pitch_kp_nm_rad": "AS_PIT_KP", "pitch_ki_nm_rads": "AS_PIT_KI",
    "pitch_kd_nms_rad": "AS_PIT_KD", "pitch_i_max_nm": "AS_PIT_IMAX",
    "pitch_out_max_nm": "AS_PIT_MAX",
    "yaw_kp_nm_rad": "AS_YAW_KP", "yaw_ki_nm_rads": "AS_YAW_KI", "yaw_kd_nms_rad": "AS_YAW_KD",
    "yaw_i_max_nm": "AS_YAW_IMAX", "yaw_out_max_nm": "AS_YAW_MAX",
    "yaw_rate_ff_nms_rad": "AS_YAW_FF",
    "climb_rate_max_m_s": "AS_SPEED_UP", "descent_rate_max_m_s": "AS_SPEED_DN",
    "yaw_rate_max_rad_s": "AS_YAW_RATE", "depth_brake_m_s2": "AS_DEP_BRAKE",
    "arm_learn_s": "AS_ARM_TC", "arm_max_m": "AS_ARM_MAX",
    "yaw_brake_rad_s2": "AS_YAW_BRAKE", "surface_depth_m": "AS_SURF_DEPTH",
    "throttle_band": "AS_THR_DZ", "yaw_band": "AS_YAW_DZ",
    "depth_settle_m_s": "AS_DEP_SETTLE", "yaw_settle_rad_s": "AS_YAW_SETTLE",
    "settle_timeout_s": "AS_SETTLE_T", "tilt_ff": "AS_TILT_FF",
}
