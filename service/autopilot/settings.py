"""The daemon's side of the autopilot rules: what of its config and vehicle file they look at."""

from __future__ import annotations

from dataclasses import dataclass

from allocator import Vehicle
from service.autopilot import ardusub_params as ap
from service.config.daemon_config import FailsafeAction, Fallback, OutputMode, ServiceConfig

__all__ = ["DaemonSettings", "settings_from_config"]


@dataclass(frozen=True)
class DaemonSettings:
    """The daemon's side of the rules (from its config and vehicle file)."""

    mode: OutputMode
    system_id: int  # ours: the vehicle's system id, what we send as in script mode
    component_id: int  # ours (script mode: must be the script's RVA_COMPID)
    output_rate_hz: float
    thruster_outputs: tuple[int, ...]  # servo output number of each thruster (vehicle file)
    rc_channels: tuple[int, ...] = ()  # rc_override: the RC channel carrying each thruster
    fallback: Fallback = Fallback.NEUTRAL
    source_system: int | None = None  # rc_override: the system id we send as; None = auto
    target_system: int | None = None  # the autopilot's system id we address; None = system_id
    script_version: float | None = None  # the version our script reports in RVA_VER
    pwm_range_us: tuple[float, float] | None = None  # the PWM range our thrusters use
    frame_config: int | None = None  # the ArduSub FRAME_CONFIG of this vehicle (None: unchecked)
    gcs_system_ids: tuple[int, ...] = ()  # the pilot's ground stations (button forwarding)
    failsafe_holds_depth: bool = False  # failsafe.action depth_hold (FS_ACTION 1)
    # shared link (behind a MAVLink router, ArduSub gets the pilot's own MANUAL_CONTROL): the
    # daemon's buttons as (number, function), which ArduSub must leave alone; () otherwise
    shared_buttons: tuple[tuple[int, str], ...] = ()

    @property
    def output_period_ms(self) -> float:
        """One output period, ms."""
        return 1000.0 / self.output_rate_hz



def settings_from_config(
    config: ServiceConfig,
    vehicle: Vehicle,
    *,
    script_version: float | None = None,
    source_system: int | None = None,
) -> DaemonSettings:
    """The rules' view of a daemon config and its vehicle file.

    `source_system` overrides `output.source_system` (pass the one in force when it is
    `auto` and was resolved from the autopilot).
    """
    out = config.output
    mode = out.mode
    outputs = tuple(t.channel for t in vehicle.thrusters)
    rc_channels: tuple[int, ...] = ()
    if mode is OutputMode.RC_OVERRIDE:
        rc_channels = out.channels or tuple(range(9, 9 + vehicle.n_thrusters))
    elif out.channels is not None:
        outputs = out.channels
    frame = {6: ap.FRAME_VECTORED, 8: ap.FRAME_VECTORED_6DOF}.get(vehicle.n_thrusters)
    source = out.source_system if source_system is None else source_system
    return DaemonSettings(
        mode=mode,
        system_id=config.identity.system_id,
        component_id=config.identity.component_id,
        output_rate_hz=out.rate_hz,
        thruster_outputs=outputs,
        rc_channels=rc_channels,
        fallback=config.autopilot.fallback,
        source_system=source,
        target_system=config.links.autopilot_system_id,
        script_version=script_version,
        pwm_range_us=(float(vehicle.pwm_min_us), float(vehicle.pwm_max_us)),
        frame_config=frame,
        gcs_system_ids=config.pilot.gcs_system_ids,
        failsafe_holds_depth=config.failsafe.action is FailsafeAction.DEPTH_HOLD,
        shared_buttons=(tuple((n, f.value) for n, f in config.pilot.buttons.items())
                        if config.links.gcs == config.links.autopilot else ()),
    )
