"""ArduSub's parameters that decide who drives the thrusters, with ArduSub's types and defaults.

Names, types and defaults as in ArduPilot master (ArduSub V4.7.0-dev): ``ArduSub/Parameters.cpp``
(``FS_PILOT_*``, ``JS_*``, ``FRAME_CONFIG``, ``BTNn_*``), ``libraries/GCS_MAVLink``
(``MAV_SYSID``, ``MAV_GCS_SYSID``; older firmware: ``SYSID_THISMAV``, ``SYSID_MYGCS``),
``libraries/RC_Channel/RC_Channels_VarInfo.h`` (``RC_OVERRIDE_TIME``),
``libraries/SRV_Channel`` (``SERVOn_*``), ``libraries/AP_Motors/AP_Motors6DOF.cpp`` (``MOT_*``)
and ``libraries/AP_Scripting`` (``SCR_ENABLE``). ``SERVO1..6_FUNCTION`` default to Motor1..6
(33..38): the motor library claims the outputs of the vectored frame's six motors at boot.
Only a small subset of ArduSub's ~1,370 parameters is modelled.
"""

from __future__ import annotations

from dataclasses import dataclass

from simulator.ardusub.joystick import DEFAULT_BUTTONS, MAX_BUTTONS
from simulator.base.params import ParamSpec, ParamType

__all__ = [
    "ACCEPTS_DO_SET_SERVO",
    "FRAME_VECTORED",
    "FRAME_VECTORED_6DOF",
    "FUNCTION_DISABLED",
    "FUNCTION_MOTOR1",
    "FUNCTION_RCIN1",
    "FUNCTION_RCIN1_SCALED",
    "FUNCTION_RC_PASSTHRU",
    "SERVO_OUTPUTS",
    "IdNames",
    "ardusub_param_specs",
    "motor_of_function",
]

SERVO_OUTPUTS = 16  # SERVO_OUTPUT_RAW servo1..16; ArduSub's NUM_SERVO_CHANNELS on most boards

# SERVOn_FUNCTION values (libraries/SRV_Channel/SRV_Channel.h, Aux_servo_function_t)
FUNCTION_DISABLED = 0
FUNCTION_RC_PASSTHRU = 1  # k_manual: RC channel n drives output n
_SPRAYER_PUMP, _SPRAYER_SPINNER, _GRIPPER = 22, 23, 28
FUNCTION_MOTOR1 = 33  # Motor1..Motor8 = 33..40
_MOTOR9 = 82  # Motor9..Motor12 = 82..85
FUNCTION_RCIN1 = 51  # RCIN1..RCIN16 = 51..66
FUNCTION_RCIN1_SCALED = 140  # RCIN1Scaled..RCIN16Scaled = 140..155

# DO_SET_SERVO is accepted only on outputs with these functions
# (libraries/AP_ServoRelayEvents/AP_ServoRelayEvents.cpp, do_set_servo)
ACCEPTS_DO_SET_SERVO = frozenset(
    {FUNCTION_DISABLED, FUNCTION_RC_PASSTHRU, _SPRAYER_PUMP, _SPRAYER_SPINNER, _GRIPPER}
    | set(range(FUNCTION_RCIN1, FUNCTION_RCIN1 + 16))
    | set(range(FUNCTION_RCIN1_SCALED, FUNCTION_RCIN1_SCALED + 16))
)

# FRAME_CONFIG values (AP_Motors6DOF sub_frame_t)
FRAME_VECTORED = 1
FRAME_VECTORED_6DOF = 2


def motor_of_function(function: int) -> int | None:
    """The motor number (1..12) a SERVOn_FUNCTION drives, or None."""
    if FUNCTION_MOTOR1 <= function < FUNCTION_MOTOR1 + 8:
        return function - FUNCTION_MOTOR1 + 1
    if _MOTOR9 <= function < _MOTOR9 + 4:
        return function - _MOTOR9 + 9
    return None


@dataclass(frozen=True)
class IdNames:
    """The names of the id parameters: ``MAV_SYSID``/``MAV_GCS_SYSID`` or the older ones."""

    own: str = "MAV_SYSID"
    gcs: str = "MAV_GCS_SYSID"

    @classmethod
    def legacy(cls) -> IdNames:
        """The names before ArduPilot 4.7 (``SYSID_THISMAV``, ``SYSID_MYGCS``)."""
        return cls("SYSID_THISMAV", "SYSID_MYGCS")


def ardusub_param_specs(system_id: int = 1, ids: IdNames | None = None) -> list[ParamSpec]:
    """The modelled ArduSub parameters, in index order; ``system_id`` is the default own id."""
    ids = IdNames() if ids is None else ids
    i8, i16, f32 = ParamType.INT8, ParamType.INT16, ParamType.REAL32
    specs = [
        ParamSpec(ids.own, i16, system_id, reboot_required=True),
        ParamSpec(ids.gcs, i16, 255),
        ParamSpec("FRAME_CONFIG", i8, FRAME_VECTORED, reboot_required=True),
        ParamSpec("SCR_ENABLE", i8, 0, reboot_required=True),
        ParamSpec("RC_OVERRIDE_TIME", f32, 3.0),
        ParamSpec("FS_PILOT_INPUT", i8, 2),  # 0 disabled, 1 warn only, 2 disarm
        ParamSpec("FS_PILOT_TIMEOUT", f32, 3.0),
        ParamSpec("JS_GAIN_DEFAULT", f32, 0.5),
        ParamSpec("JS_GAIN_MAX", f32, 1.0),
        ParamSpec("JS_GAIN_MIN", f32, 0.25),
        ParamSpec("JS_GAIN_STEPS", i8, 4),
        ParamSpec("JS_THR_GAIN", f32, 1.0),
        ParamSpec("JS_LIGHTS_STEPS", i8, 8),
        ParamSpec("ACRO_YAW_P", f32, 4.5),
        ParamSpec("MOT_PWM_MIN", i16, 1100),
        ParamSpec("MOT_PWM_MAX", i16, 1900),
        ParamSpec("MOT_FV_CPLNG_K", f32, 1.0),
    ]
    specs += [ParamSpec(f"MOT_{k}_DIRECTION", i8, 1) for k in range(1, 9)]
    for n in range(1, SERVO_OUTPUTS + 1):
        function = FUNCTION_MOTOR1 + n - 1 if n <= 6 else FUNCTION_DISABLED
        specs += [
            ParamSpec(f"SERVO{n}_FUNCTION", i16, function),
            ParamSpec(f"SERVO{n}_MIN", i16, 1100),
            ParamSpec(f"SERVO{n}_MAX", i16, 1900),
            ParamSpec(f"SERVO{n}_TRIM", i16, 1500),
        ]
    for b in range(MAX_BUTTONS):
        function, shifted = DEFAULT_BUTTONS[b] if b < len(DEFAULT_BUTTONS) else (0, 0)
        specs += [ParamSpec(f"BTN{b}_FUNCTION", i8, function),
                  ParamSpec(f"BTN{b}_SFUNCTION", i8, shifted)]
    return specs
