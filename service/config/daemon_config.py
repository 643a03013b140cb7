"""The daemon configuration (`config/daemon.yaml`): a frozen dataclass per section, declared once.

Each section's fields carry type, default, bounds and description (pydantic dataclasses, strict
value types from `service.config.declare`); the same declarations validate the file, render
`docs/config-reference.md` (`service.config.reference`) and bound the seeded parameters.

`load_service_config(path)` reads the YAML file, checks every value, refuses unknown keys, and
raises `ConfigError` ("<file>: <key.path>: <reason>, got <value>") on the first problem. Paths in
the file (vehicle, parameter file, key file, status file) are relative to the file's directory.
The `mqtt:` section is declared in `service.config.mqtt_config` and read by its
`parse_mqtt_config` (it also checks the keys that depend on each other).
The vehicle file itself is loaded by the daemon with `allocator.load_vehicle`.
A key that seeds a tunable parameter (pilot.deadzone, pilot.expo, pilot.gain.*,
failsafe.timeout_s, failsafe.hold_s, output.rate_hz, battery.threshold_v, battery.stale_s) is
bounded by that parameter's range, `service.config.declare.PARAM_RANGES`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated, Any

import pydantic.dataclasses
from pydantic import (
    AfterValidator,
    BeforeValidator,
    Field,
    Strict,
    TypeAdapter,
    ValidationError,
)

from allocator import DirectionPolicy, Distribution, Feasibility
from allocator.errors import NO_VALUE
from allocator.yaml_loading import ConfigFileError, load_yaml_file
from mavlink_bridge import parse_endpoint_url
from service.config.declare import (
    BASE_DIR,
    SECTION,
    Flag,
    Number,
    RelativePath,
    config_error,
    seeded,
)
from service.config.mqtt_config import MqttConfig, parse_mqtt_config
from service.config.pilot_controls import DEFAULT_BUTTONS, ButtonMap, GainConfig, default_buttons
from service.config.values import (
    LOG_LEVELS,
    Channel,
    ComponentId,
    Endpoint,
    FailsafeAction,
    Fallback,
    FullStick,
    OutputMode,
    SystemId,
    ZMode,
    check_log_level,
    distinct_channels,
    full_stick_tuple,
    system_or_auto,
)
from service.errors import ConfigError

__all__ = [
    "AllocationConfig",
    "ArmingConfig",
    "AutopilotConfig",
    "BatteryConfig",
    "FailsafeAction",
    "FailsafeConfig",
    "Fallback",
    "FullStick",
    "IdentityConfig",
    "LinksConfig",
    "MqttConfig",
    "OutputConfig",
    "OutputMode",
    "ParametersConfig",
    "PilotConfig",
    "ServiceConfig",
    "SigningSection",
    "TelemetryConfig",
    "ZMode",
    "load_service_config",
    "parse_link_url",
]


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class IdentityConfig:
    """Who we are on the MAVLink network."""

    system_id: SystemId = Field(default=1, description="the vehicle's MAVLink system id")
    component_id: SystemId = Field(
        default=191, description="our component id (MAV_COMP_ID_ONBOARD_COMPUTER)")


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class LinksConfig:
    """The two UDP links and the autopilot's ids (target of our commands)."""

    gcs: Endpoint = Field(default="udpin:0.0.0.0:14550", description="the ground-station link")
    autopilot: Endpoint = Field(default="udpout:127.0.0.1:14555", description="the autopilot link")
    autopilot_system_id: SystemId = Field(
        default=1, description="the autopilot's system id (default: identity.system_id)")
    autopilot_component_id: ComponentId = Field(
        default=1, description="the autopilot's component id (MAV_COMP_ID_AUTOPILOT1)")


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class PilotConfig:
    """Stick mapping: who may drive, and full-stick wrench per DOF [X Y Z K M N] (N, N·m)."""

    gcs_system_ids: tuple[SystemId, ...] = Field(
        default=(255,), min_length=1,
        description="system ids whose MANUAL_CONTROL drives the vehicle")
    z_mode: ZMode = Field(default=ZMode.ARDUSUB, description=(
        "how MANUAL_CONTROL.z is scaled: ardusub 0..1000, 500 neutral; symmetric -1000..1000"))
    full_stick: Annotated[tuple[Number, ...], BeforeValidator(full_stick_tuple)] = Field(
        default=FullStick().as_tuple(), min_length=6, max_length=6,
        description="full-stick wrench per DOF (mapping X Y Z K M N, N and N·m)")
    deadzone: Number = seeded("PILOT_DZ", 0.05, "stick dead zone, fraction of full stick")
    expo: Number = seeded("PILOT_EXPO", 0.0, "stick expo, 0 linear .. 1 cubic")
    gain: GainConfig = Field(default_factory=GainConfig, description=(
        "pilot gain, ArduSub's JS_GAIN_*: the `pilot.gain:` table below"))
    buttons: ButtonMap = Field(
        default_factory=default_buttons,
        description=("the daemon's joystick buttons: MANUAL_CONTROL button number (0..31) -> "
                     "function (gain_up, gain_down, arm, disarm, mode_manual, mode_stabilize, "
                     "mode_depth_hold, reserved); they act on the press and never reach the "
                     "autopilot; default: ArduSub's own buttons for the modes and the gain"),
        json_schema_extra={"default": {str(k): v.value for k, v in DEFAULT_BUTTONS.items()}})


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class AllocationConfig:
    """Initial allocation modes (live-tunable as ALLOC_FEAS / ALLOC_DIST / ALLOC_COUPLE /
    ALLOC_DIR)."""

    feasibility: Feasibility = Field(
        default=Feasibility.EXACT, description="saturation handling (parameter ALLOC_FEAS)")
    distribution: Distribution = Field(
        default=Distribution.MIN_NORM, description="thrust distribution (parameter ALLOC_DIST)")
    compensate_coupling: Flag = Field(default=True, description=(
        "later subsystems cancel what earlier ones' thrusters produce in their DOFs (e.g. the "
        "verticals cancel the roll that the horizontals make in a sway; ALLOC_COUPLE)"))
    direction_policy: DirectionPolicy = Field(default=DirectionPolicy.WHOLE_WRENCH, description=(
        "whole_wrench: one scale for the whole wrench keeps the pilot's 6-D direction when a "
        "subsystem saturates; per_subsystem: each keeps its own (Garus' decomposition; ALLOC_DIR)"))


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class OutputConfig:
    """Output to the autopilot."""

    mode: OutputMode = Field(
        default=OutputMode.SCRIPT, description=(
            "how thruster commands reach the autopilot (script: our ArduSub script, "
            "docs/autopilot-script.md)"))
    rate_hz: Number = seeded("OUT_RATE_HZ", 50.0, "output rate, Hz")
    channels: Annotated[tuple[Channel, ...] | None, AfterValidator(distinct_channels)] = Field(
        default=None, min_length=1,
        description=("output channel per thruster; null: 9, 10, .. (rc_override) or each "
                     "thruster's `channel` in the vehicle file (script, servo)"))
    actuator_index: Annotated[int, Strict()] = Field(
        default=0, ge=0, le=31,
        description="DO_SET_ACTUATOR param 7: 0 = actuators 1-6, 1 = 7-12, ...")
    source_system: Annotated[int | None, BeforeValidator(system_or_auto)] = Field(
        default=None,
        description=("rc_override: the system id our overrides are sent as (auto: the "
                     "autopilot's MAV_GCS_SYSID, read at preflight), 1..255"))


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class AutopilotConfig:
    """How the daemon shares the vehicle with the autopilot."""

    fallback: Fallback = Field(default=Fallback.NEUTRAL, description=(
        "what drives the thrusters when our commands lapse; must agree with the script's "
        "RVA_FALLBACK"))


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class FailsafeConfig:
    """Pilot-input failsafe."""

    timeout_s: Number = seeded("FS_TIMEOUT", 1.0, (
        "no valid pilot input this long -> the failsafe action, s (ArduSub's FS_PILOT_TIMEOUT "
        "range)"))
    action: FailsafeAction = Field(default=FailsafeAction.NEUTRAL, description=(
        "what the failsafe does: neutral; depth_hold: the assists hold depth with the sticks "
        "centred when a depth source is valid, neutral otherwise (seeds FS_ACTION)"))
    hold_s: Number = seeded("FS_HOLD_S", 30.0, (
        "depth_hold: neutral after holding this long without pilot input, s"))


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class BatteryConfig:
    """The supply voltage of the thruster curve: the battery's, from the autopilot's telemetry."""

    follow: Flag = Field(default=True, description=(
        "read the curve at the autopilot's battery voltage (false: at SUPPLY_V) (seeds "
        "BATT_FOLLOW)"), json_schema_extra={"parameter": "BATT_FOLLOW"})
    threshold_v: Number = seeded("BATT_THRESH", 0.2, (
        "rebuild the allocator when the filtered voltage moves this far from the one in use, V"))
    stale_s: Number = seeded("BATT_STALE", 5.0, (
        "no plausible sample this long -> back to SUPPLY_V, s"))
    filter_tau_s: Number = Field(default=2.0, ge=0.1, le=60.0, description=(
        "time constant of the voltage's low-pass filter, s"))
    max_jump_v: Number = Field(default=1.5, ge=0.2, le=10.0, description=(
        "a sample this far from the filtered voltage is ignored (3 in a row that agree: a new "
        "level), V"))


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class ArmingConfig:
    """Arming policy."""

    start_armed: Flag = Field(
        default=False, description="arm once the autopilot preflight passed (bench only!)")
    follow_autopilot: Flag = Field(
        default=False,
        description="mirror the autopilot HEARTBEAT's armed bit (always in script mode)")


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class ParametersConfig:
    """Where tuned parameters persist (None: not persisted)."""

    file: RelativePath | None = Field(
        default=None, description="parameter file (JSON); null: not persisted")


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class SigningSection:
    """MAVLink 2 signing on both links."""

    key_file: RelativePath | None = Field(
        default=None, description="32-byte secret key file (chmod 600)")
    require_signing: Flag = Field(
        default=False, description="drop unsigned or badly signed frames (needs key_file)")
    sign_outgoing: Flag = Field(default=True, description="sign what we send (when a key is set)")
    link_id: Annotated[int, Strict()] = Field(
        default=0, ge=0, le=255, description="our signing link id")


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class TelemetryConfig:
    """Telemetry to the ground station and the observable counters."""

    rate_hz: Number = Field(default=10.0, ge=0.1, le=10.0, description=(
        "ACTUATOR_OUTPUT_STATUS + NAMED_VALUE_FLOAT rate, Hz"))
    status_file: RelativePath | None = Field(default=None, description=(
        "JSON status written every second (counters, state); null: none"))
    counters_log_s: Number = Field(default=60.0, ge=1.0, le=86_400.0, description=(
        "period of the counters log line, s"))


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class ServiceConfig:
    """The whole daemon configuration: what `config/daemon.yaml` may hold (each section
    optional), and the file it came from."""

    vehicle: RelativePath = Field(description="path of the vehicle file (required)")
    identity: IdentityConfig = Field(default_factory=IdentityConfig)
    links: LinksConfig = Field(default_factory=LinksConfig)
    pilot: PilotConfig = Field(default_factory=PilotConfig)
    allocation: AllocationConfig = Field(default_factory=AllocationConfig)
    output: OutputConfig = Field(default_factory=OutputConfig)
    autopilot: AutopilotConfig = Field(default_factory=AutopilotConfig)
    failsafe: FailsafeConfig = Field(default_factory=FailsafeConfig)
    battery: BatteryConfig = Field(default_factory=BatteryConfig)
    arming: ArmingConfig = Field(default_factory=ArmingConfig)
    parameters: ParametersConfig = Field(default_factory=ParametersConfig)
    signing: SigningSection = Field(default_factory=SigningSection)
    telemetry: TelemetryConfig = Field(default_factory=TelemetryConfig)
    mqtt: MqttConfig = Field(
        default_factory=MqttConfig, description="MQTT telemetry and tuning (off by default)")
    log_level: Annotated[str, Strict(), AfterValidator(check_log_level)] = Field(
        default="INFO", description=f"one of {', '.join(LOG_LEVELS)}")
    source: str = Field(
        default="<defaults>", description="the file this configuration came from (not a key)")

    @property
    def vehicle_path(self) -> Path:
        """The vehicle file (the `vehicle` key, relative to the config file's directory)."""
        return self.vehicle

    def replace(self, **changes: Any) -> ServiceConfig:
        """A copy with some top-level fields replaced (command-line overrides), validated."""
        return dataclasses.replace(self, **changes)


def parse_link_url(text: object, path: str, key: str) -> str:
    """Validate an endpoint URL ("udpin:0.0.0.0:14550"); raise ConfigError naming path and key."""
    if not isinstance(text, str):
        raise ConfigError(path, key, text, "must be a string like udpin:0.0.0.0:14550")
    try:
        parse_endpoint_url(text)
    except ValueError as exc:
        raise ConfigError(path, key, text, f"invalid endpoint URL ({exc})") from exc
    return text


def _prepare(raw: dict[Any, Any]) -> dict[Any, Any]:
    """An empty section (`pilot:` with nothing under it) reads as absent; and
    links.autopilot_system_id defaults to identity.system_id (same vehicle, same id)."""
    raw = {k: v for k, v in raw.items() if v is not None or k == "vehicle"}
    identity, links = raw.get("identity"), raw.get("links", {})
    if (isinstance(identity, dict) and "system_id" in identity and isinstance(links, dict)
            and "autopilot_system_id" not in links):
        raw["links"] = {**links, "autopilot_system_id": identity["system_id"]}
    return raw


_FILE = TypeAdapter(ServiceConfig)


def load_service_config(path: str | Path) -> ServiceConfig:
    """Load and validate a daemon config file; raises ConfigError naming file, key and value."""
    file = Path(path)
    where = str(path)
    try:
        raw = load_yaml_file(file)
    except ConfigFileError as exc:  # too large, not UTF-8, aliases, too deep, not YAML
        raise ConfigError(where, exc.where, NO_VALUE, exc.reason) from exc
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError(where, "<root>", raw, "must be a mapping")
    if "source" in raw:  # a field of the configuration, filled in here: not a key of the file
        raise ConfigError(where, "source", raw["source"], "unknown key")
    prepared = _prepare(raw)
    mqtt = prepared.pop("mqtt", None)  # its own reader: keys that depend on each other
    try:
        parsed = _FILE.validate_python({**prepared, "source": where},
                                       context={BASE_DIR: file.resolve().parent})
    except ValidationError as exc:
        raise config_error(exc, where, ServiceConfig) from exc
    if parsed.signing.require_signing and parsed.signing.key_file is None:
        raise ConfigError(where, "signing.require_signing", True, "needs signing.key_file")
    return parsed.replace(mqtt=parse_mqtt_config(mqtt, where))
