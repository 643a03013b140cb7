"""The value kinds of the daemon configuration: modes, ids, endpoints, the full-stick wrench.

Declared here, used by the sections of `service.config.daemon_config` (which re-exports the
enums): each kind checks one value and says why in the words the one-line error shows.
"""

from __future__ import annotations

import enum
from typing import Annotated, Any

import pydantic.dataclasses
from pydantic import AfterValidator, Field, Strict

from mavlink_bridge import parse_endpoint_url
from service.config.declare import SECTION, Number

__all__ = [
    "DOF_KEYS",
    "LOG_LEVELS",
    "Button",
    "Channel",
    "ComponentId",
    "Endpoint",
    "FailsafeAction",
    "Fallback",
    "FullStick",
    "OutputMode",
    "SystemId",
    "ZMode",
    "check_log_level",
    "distinct_channels",
    "full_stick_tuple",
    "system_or_auto",
]

DOF_KEYS = ("X", "Y", "Z", "K", "M", "N")
# Full-stick wrench for a standard BlueROV2 at 16 V: roughly what the vehicle can do along each
# axis alone (4 × 0.707 × ~45 N ≈ 127 N surge; 2 × 39.9 N climb, bluerov2-t200.md §1.3).
_DEFAULT_FULL_STICK = {"X": 100.0, "Y": 100.0, "Z": 80.0, "K": 4.0, "M": 0.2, "N": 15.0}
LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR")


class ZMode(enum.Enum):
    """How MANUAL_CONTROL.z is scaled."""

    ARDUSUB = "ardusub"  # 0..1000, 500 neutral (what QGroundControl and MAVSDK send to a sub)
    SYMMETRIC = "symmetric"  # -1000..1000, 0 neutral (the MAVLink spec's range)


class OutputMode(enum.Enum):
    """How thruster commands reach the autopilot."""

    SCRIPT = "script"  # RC_CHANNELS_OVERRIDE to our ArduSub script (docs/autopilot-script.md)
    RC_OVERRIDE = "rc_override"  # RC_CHANNELS_OVERRIDE, PWM on each thruster's channel
    SERVO = "servo"  # COMMAND_LONG MAV_CMD_DO_SET_SERVO per channel, PWM µs
    ACTUATOR = "actuator"  # COMMAND_LONG MAV_CMD_DO_SET_ACTUATOR, normalised [-1, 1]


class FailsafeAction(enum.Enum):
    """What the failsafe does (config key ``failsafe.action``, parameter FS_ACTION)."""

    NEUTRAL = "neutral"  # every thruster at neutral at once
    DEPTH_HOLD = "depth_hold"  # the assists hold depth, sticks centred; neutral without depth

    @property
    def code(self) -> int:
        """The FS_ACTION value."""
        return 0 if self is FailsafeAction.NEUTRAL else 1

    @classmethod
    def of_code(cls, value: float) -> FailsafeAction:
        """The action of a FS_ACTION value (0 or 1)."""
        return cls.DEPTH_HOLD if int(value) == 1 else cls.NEUTRAL


class Fallback(enum.Enum):
    """What drives the thrusters when our commands lapse (script mode; `RVA_FALLBACK`)."""

    NEUTRAL = "neutral"  # the script holds neutral; ArduSub's mixer never gets live sticks
    AUTOPILOT = "autopilot"  # ArduSub's own mixer, fed the pilot's sticks, takes over

    @property
    def script_value(self) -> int:  # the script's RVA_FALLBACK for it
        return 0 if self is Fallback.NEUTRAL else 1


def _endpoint(text: str) -> str:
    try:
        parse_endpoint_url(text)
    except ValueError as exc:
        raise ValueError(f"invalid endpoint URL ({exc})") from exc
    return text


Endpoint = Annotated[str, Strict(), AfterValidator(_endpoint)]
SystemId = Annotated[int, Strict(), Field(ge=1, le=255)]
ComponentId = Annotated[int, Strict(), Field(ge=0, le=255)]
Button = Annotated[int, Strict(), Field(ge=0, le=31)]
Channel = Annotated[int, Strict(), Field(ge=1, le=18)]


def system_or_auto(value: object) -> object:
    # `auto` (the default): the autopilot's MAV_GCS_SYSID as read at preflight; None is how
    # code spells it (dataclasses.replace hands the current value back in)
    if value == "auto" or value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError("must be auto or an integer 1..255")
    if not 1 <= value <= 255:
        raise ValueError("must be in [1, 255]")
    return value


def distinct_channels(values: tuple[int, ...] | None) -> tuple[int, ...] | None:
    if values is not None and len(set(values)) != len(values):
        raise ValueError("channel numbers must be distinct")
    return values


def check_log_level(text: str) -> str:
    if text.upper() not in LOG_LEVELS:
        raise ValueError(f"must be one of {', '.join(LOG_LEVELS)}")
    return text.upper()


def _dof(letter: str, what: str) -> Any:
    return Field(default=_DEFAULT_FULL_STICK[letter], ge=0.0, le=10_000.0, description=what)


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class FullStick:
    """Full-stick wrench per DOF (N, N·m): what a full stick deflection asks for."""

    X: Number = _dof("X", "surge force, N")
    Y: Number = _dof("Y", "sway force, N")
    Z: Number = _dof("Z", "heave force, N")
    K: Number = _dof("K", "roll moment, N·m")
    M: Number = _dof("M", "pitch moment, N·m")
    N: Number = _dof("N", "yaw moment, N·m")

    def as_tuple(self) -> tuple[float, ...]:
        """[X Y Z K M N]."""
        return tuple(float(getattr(self, k)) for k in DOF_KEYS)


def full_stick_tuple(value: object) -> object:
    # the file names each DOF; code (and tests) may hand the six numbers in order
    if isinstance(value, FullStick):
        return value.as_tuple()
    if isinstance(value, dict):
        return FullStick(**value).as_tuple()
    if value is None:
        return FullStick().as_tuple()
    if not isinstance(value, tuple):
        raise ValueError("must be a mapping of X Y Z K M N")
    return value
