"""What the autopilot's parameters must be for our output mode to reach the thrusters.

Pure rules, no I/O: given what the daemon is set to (`DaemonSettings`) and the autopilot's
parameter values (a dict, a parameter that could not be read is None), `evaluate` returns one
`Finding` per mismatch, in plain words. The daemon's preflight refuses to arm while a fatal one
exists; `rovalloc setup-autopilot` shows them and writes `Finding.needed_value` where a single
value fixes it.

The facts behind each rule are in docs/autopilot-script.md (the script's contract) and the
ArduSub reference note (who ArduSub listens to, what RCIN passthrough holds, DO_SET_SERVO's
refusal of Motor outputs and DO_SET_ACTUATOR's UNSUPPORTED).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from service.autopilot import ardusub_params as ap
from service.autopilot.ardusub_params import (
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    OLDER_NAMES,
    function_name,
    gcs_sysid,
)
from service.autopilot.settings import DaemonSettings, settings_from_config
from service.config.daemon_config import Fallback, OutputMode

__all__ = [
    "MAV_AUTOPILOT_ARDUPILOTMEGA",
    "OLDER_NAMES",
    "DaemonSettings",
    "Finding",
    "evaluate",
    "fatal",
    "function_name",
    "gcs_sysid",
    "required_parameters",
    "settings_from_config",
]

_SCRIPT_HOLD_MAX_MS = 400.0  # a longer hold is a longer run under thrust after we die
_HOLD_PERIODS = 5  # the hold must outlast this many output periods (a lost frame or two)
_HOLD_DEFAULT_MS = 200.0
_RC_OVERRIDE_PERIODS = 5
_FS_PILOT_DISARM = 2  # ArduSub FS_PILOT_INPUT: 0 disabled, 1 warn only, 2 disarm
_BUTTON_FUNCTION = "BTN{}_FUNCTION"


@dataclass(frozen=True)
class Finding:
    """One autopilot parameter that does not fit our output mode."""

    parameter: str  # the autopilot parameter (or `output.mode` for a mode it cannot serve)
    found: float | None  # None: not readable (absent on this firmware, or no answer)
    needed: str  # the value(s) that would work, in words ("33 (Motor1)", "not 1")
    reason: str  # why, in plain words
    needs_reboot: bool = False  # the autopilot takes a new value only after a reboot
    fatal: bool = True  # our commands cannot reach the thrusters (or not safely) as it is
    needed_value: float | None = None  # one value that fixes it (for setup-autopilot --apply)

    def text(self) -> str:
        """One line for the log, a STATUSTEXT or the status file."""
        found = "not readable" if self.found is None else f"is {_number(self.found)}"
        reboot = " (reboot after changing)" if self.needs_reboot else ""
        return f"{self.parameter} {found}, needs {self.needed}: {self.reason}{reboot}"


# a per-output rule: (settings, output number, thruster index, SERVOn_FUNCTION) -> finding
_Rule = Callable[[DaemonSettings, int, int, "float | None"], "Finding | None"]


def fatal(findings: list[Finding]) -> list[Finding]:
    """The findings that must stop arming."""
    return [f for f in findings if f.fatal]


def required_parameters(settings: DaemonSettings) -> tuple[str, ...]:
    """The autopilot parameters `evaluate` looks at for these settings, in reading order."""
    outputs = tuple(f"SERVO{n}_FUNCTION" for n in settings.thruster_outputs)
    buttons = tuple(_BUTTON_FUNCTION.format(n) for n, _ in settings.shared_buttons)
    if settings.mode is OutputMode.SCRIPT:
        script = ("SCR_ENABLE", "RVA_VER", "RVA_SYSID", "RVA_COMPID", "RVA_HOLD_MS",
                  "RVA_FALLBACK", "RVA_OUT_MASK", "RVA_PWM_MIN", "RVA_PWM_MAX")
        frame = ("FRAME_CONFIG",) if settings.frame_config is not None else ()
        hold = ("FS_PILOT_INPUT",) if settings.failsafe_holds_depth else ()
        return (*script, *ap.OWN_SYSID_NAMES, *ap.GCS_SYSID_NAMES, *outputs, *frame, *hold,
                *buttons)
    if settings.mode is OutputMode.RC_OVERRIDE:
        return (*ap.GCS_SYSID_NAMES, "RC_OVERRIDE_TIME", *outputs, *buttons)
    if settings.mode is OutputMode.SERVO:
        return (*outputs, *buttons)
    return ()


def evaluate(
    settings: DaemonSettings,
    params: Mapping[str, float | None],
    *,
    autopilot_type: int | None = MAV_AUTOPILOT_ARDUPILOTMEGA,
) -> list[Finding]:
    """Every mismatch between the autopilot's `params` and what `settings` need.

    `autopilot_type` is the autopilot's HEARTBEAT `autopilot` field (None: unknown). The
    ArduSub rules apply when it is ArduPilot; the `actuator` mode is refused there (ArduPilot
    answers DO_SET_ACTUATOR with MAV_RESULT_UNSUPPORTED) and the script mode needs it.
    """
    ardupilot = autopilot_type == MAV_AUTOPILOT_ARDUPILOTMEGA
    mode = settings.mode
    if mode is OutputMode.ACTUATOR:
        if not ardupilot:
            return []
        return [Finding("output.mode", None, "script, rc_override or servo",
                        "ArduPilot answers DO_SET_ACTUATOR with UNSUPPORTED: nothing would move")]
    if not ardupilot:
        if mode is OutputMode.SCRIPT:
            return [Finding("output.mode", None, "an ArduSub autopilot",
                            "the script output mode needs ArduSub with our Lua script")]
        return []
    if mode is OutputMode.SCRIPT:
        found = _script(settings, params)
    elif mode is OutputMode.RC_OVERRIDE:
        found = _rc_override(settings, params)
    else:
        found = _servo(settings, params)
    return found + _shared_buttons(settings, params)


def _shared_buttons(s: DaemonSettings, p: Mapping[str, float | None]) -> list[Finding]:
    # behind a router the autopilot gets the pilot's own frames: the daemon cannot clear its
    # buttons from them, so ArduSub must not act on those buttons itself (ArduSub/joystick.cpp)
    out: list[Finding] = []
    for n, function in s.shared_buttons:
        name = _BUTTON_FUNCTION.format(n)
        value = p.get(name)
        if value is not None and value != 0:
            out.append(Finding(name, value, "0 (disabled)",
                               f"button {n} is the daemon's ({function}); behind a MAVLink "
                               "router ArduSub gets the pilot's buttons too and would act on "
                               "it as well", fatal=False, needed_value=0.0))
    return out


# ---------------------------------------------------------------------- script


def _script(s: DaemonSettings, p: Mapping[str, float | None]) -> list[Finding]:
    out: list[Finding] = []
    enable = p.get("SCR_ENABLE")
    if enable != 1:
        out.append(Finding("SCR_ENABLE", enable, "1",
                           "Lua scripting is off, so our script cannot run on the autopilot",
                           needs_reboot=True, needed_value=1))
    version = p.get("RVA_VER")
    if version is None:
        out.append(Finding("RVA_VER", None, _number(s.script_version) if s.script_version
                           else "our script's version",
                           "our script rovalloc.lua is not running on the autopilot (install it "
                           "in its scripts folder with `rovalloc setup-autopilot --apply`)",
                           needs_reboot=True))
    else:
        if s.script_version is not None and not _close(version, s.script_version):
            out.append(Finding("RVA_VER", version, _number(s.script_version),
                               "the script on the autopilot is another version than ours "
                               "(install ours with `rovalloc setup-autopilot --apply`)",
                               needs_reboot=True))
        out.extend(_script_params(s, p))
    out.extend(_ids_for_script(s, p))
    out.extend(_outputs(s, p, _motor_rule))
    frame = p.get("FRAME_CONFIG")
    if s.frame_config is not None and frame != s.frame_config:
        out.append(Finding(
            "FRAME_CONFIG", frame, f"{s.frame_config} ({ap.FRAME_NAMES.get(s.frame_config, '?')})",
            "ArduSub's own mixer drives the thrusters when our commands lapse and before the "
            "first; it must mix for this vehicle's layout",
            needs_reboot=True, fatal=s.fallback is Fallback.AUTOPILOT,
            needed_value=s.frame_config))
    pilot_fs = p.get("FS_PILOT_INPUT")
    if s.failsafe_holds_depth and pilot_fs == _FS_PILOT_DISARM:
        # ArduSub/failsafe.cpp: no MANUAL_CONTROL for FS_PILOT_TIMEOUT -> disarm; in this mode
        # nothing else of ours refreshes that timer once the pilot is lost
        out.append(Finding("FS_PILOT_INPUT", pilot_fs, "1 (warn only) to hold depth longer",
                           "ArduSub disarms FS_PILOT_TIMEOUT after the pilot's last "
                           "MANUAL_CONTROL, which ends the failsafe depth hold (FS_ACTION 1)",
                           fatal=False, needed_value=1))
    return out


def _script_params(s: DaemonSettings, p: Mapping[str, float | None]) -> list[Finding]:
    out: list[Finding] = []
    sysid = p.get("RVA_SYSID")
    if sysid is None or sysid not in (0, s.system_id):
        out.append(Finding("RVA_SYSID", sysid, f"0 or {s.system_id}",
                           f"the script must accept commands from our system id {s.system_id}",
                           needed_value=0))
    compid = p.get("RVA_COMPID")
    if compid != s.component_id:
        out.append(Finding("RVA_COMPID", compid, str(s.component_id),
                           f"the script must accept commands from our component id "
                           f"{s.component_id}", needed_value=s.component_id))
    out.extend(_hold(s, p.get("RVA_HOLD_MS")))
    fallback = p.get("RVA_FALLBACK")
    want = s.fallback.script_value
    if fallback != want:
        out.append(Finding("RVA_FALLBACK", fallback, f"{want} ({s.fallback.value})",
                           f"the daemon is set to autopilot.fallback: {s.fallback.value}; the "
                           "script must do the same when our commands lapse",
                           needed_value=want))
    mask = p.get("RVA_OUT_MASK")
    bits = sum(1 << (n - 1) for n in s.thruster_outputs)
    if mask is None or int(mask) & bits != bits:
        out.append(Finding("RVA_OUT_MASK", mask, f"all of bits {bits} (outputs "
                           f"{_list(s.thruster_outputs)})",
                           "the script refuses a whole frame that commands an output outside "
                           "its mask", needed_value=float(int(mask or 0) | bits)))
    if s.pwm_range_us is not None:
        low, high = s.pwm_range_us
        pmin, pmax = p.get("RVA_PWM_MIN"), p.get("RVA_PWM_MAX")
        if pmin is None or pmin > low:
            out.append(Finding("RVA_PWM_MIN", pmin, f"at most {_number(low)}",
                               "the script refuses frames below its range; our thrusters go "
                               f"down to {_number(low)} µs", needed_value=low))
        if pmax is None or pmax < high:
            out.append(Finding("RVA_PWM_MAX", pmax, f"at least {_number(high)}",
                               "the script refuses frames above its range; our thrusters go "
                               f"up to {_number(high)} µs", needed_value=high))
    return out


def _hold(s: DaemonSettings, hold: float | None) -> list[Finding]:
    least_ms = _HOLD_PERIODS * s.output_period_ms
    span = f"{_number(least_ms)} .. {_number(_SCRIPT_HOLD_MAX_MS)}"
    if least_ms > _SCRIPT_HOLD_MAX_MS:
        return [Finding("RVA_HOLD_MS", hold, span,
                        f"no hold fits: {_HOLD_PERIODS} output periods at {s.output_rate_hz:g} Hz "
                        f"exceed {_number(_SCRIPT_HOLD_MAX_MS)} ms; raise output.rate_hz to at "
                        f"least {_HOLD_PERIODS * 1000.0 / _SCRIPT_HOLD_MAX_MS:g} Hz")]
    if hold is not None and least_ms <= hold <= _SCRIPT_HOLD_MAX_MS:
        return []
    fix = max(_HOLD_DEFAULT_MS, math.ceil(least_ms))
    if hold is not None and hold > _SCRIPT_HOLD_MAX_MS:
        why = (f"after the daemon dies the thrusters keep its last command for the hold time; "
               f"more than {_number(_SCRIPT_HOLD_MAX_MS)} ms is too long")
    else:
        why = (f"the hold must outlast {_HOLD_PERIODS} of our output periods "
               f"({_number(s.output_period_ms)} ms each) or a lost frame drops the thrusters "
               "to the fallback")
    return [Finding("RVA_HOLD_MS", hold, span, why, needed_value=fix)]


def _ids_for_script(s: DaemonSettings, p: Mapping[str, float | None]) -> list[Finding]:
    out: list[Finding] = []
    target = s.system_id if s.target_system is None else s.target_system
    own = ap.first_value(p, ap.OWN_SYSID_NAMES)
    own_name = ap.present_name(p, ap.OWN_SYSID_NAMES)
    if own is not None and own != target:
        out.append(Finding(own_name, own, str(target),
                           f"our commands are addressed to system {target}; the script takes "
                           "only frames addressed to the autopilot's own id",
                           needed_value=target))
    if p.get("RVA_SYSID") == 0 and own is not None and own != s.system_id:
        out.append(Finding("RVA_SYSID", 0, str(s.system_id),
                           f"RVA_SYSID 0 means the autopilot's own id {_number(own)}, but we "
                           f"send as system {s.system_id}", needed_value=s.system_id))
    gcs = gcs_sysid(p)
    name = ap.present_name(p, ap.GCS_SYSID_NAMES)
    if gcs is not None and gcs == s.system_id:
        out.append(Finding(name, gcs, f"not {s.system_id} (default 255)",
                           "ArduSub would also take our script frames as its own RC input "
                           "channels 1-16 (pitch, roll, throttle, yaw...) since they come from "
                           "its ground-station id", needed_value=255))
    elif gcs is not None and s.gcs_system_ids and gcs not in s.gcs_system_ids:
        out.append(Finding(name, gcs, f"one of {_list(s.gcs_system_ids)}",
                           "ArduSub takes MANUAL_CONTROL only from this system id: the "
                           "pilot's buttons (arm, modes, lights) and the fallback sticks we "
                           "forward would be ignored", fatal=False,
                           needed_value=s.gcs_system_ids[0]))
    return out


def _motor_rule(s: DaemonSettings, n: int, _i: int, value: float | None) -> Finding | None:
    if value is not None and ap.MOTOR1 <= value <= ap.MOTOR8:
        return None
    want = f"a Motor function ({ap.MOTOR1 + n - 1} = Motor{n})"
    return Finding(f"SERVO{n}_FUNCTION", value, want,
                   f"the script's commands hold Motor outputs only; as {function_name(value)} "
                   f"output {n} would not follow our commands, nor fall back to ArduSub",
                   needs_reboot=True, needed_value=ap.MOTOR1 + n - 1 if n <= 8 else None)


# ---------------------------------------------------------------------- rc_override


def _rc_override(s: DaemonSettings, p: Mapping[str, float | None]) -> list[Finding]:
    out: list[Finding] = []
    gcs = gcs_sysid(p)
    name = ap.present_name(p, ap.GCS_SYSID_NAMES)
    if gcs is None:
        out.append(Finding(name, None, "a readable ground-station system id",
                           "ArduSub takes RC overrides only from that system id; without it "
                           "we cannot know what to send as"))
    elif s.source_system is not None and gcs != s.source_system:
        out.append(Finding(name, gcs, str(s.source_system),
                           f"ArduSub takes RC overrides only from this system id; we send as "
                           f"system {s.source_system} (output.source_system), so every "
                           "override would be dropped", needed_value=s.source_system))
    out.extend(_outputs(s, p, _rcin_rule))
    timeout = p.get("RC_OVERRIDE_TIME")
    period_s = s.output_period_ms / 1000.0
    if timeout is not None and 0 <= timeout < _RC_OVERRIDE_PERIODS * period_s:
        out.append(Finding("RC_OVERRIDE_TIME", timeout,
                           f"at least {_number(_RC_OVERRIDE_PERIODS * period_s)} s",
                           "overrides are off (0) or expire between two of our frames",
                           needed_value=3))
    else:
        held = ("forever" if timeout is None or timeout < 0 else
                f"{_number(timeout)} s, then for ever without an RC receiver")
        out.append(Finding("RC_OVERRIDE_TIME", timeout, "nothing else is possible",
                           "passthrough outputs ignore ArduSub's arming and failsafes: if the "
                           f"daemon dies its last command is held {held}; use output mode "
                           "script for neutral on the daemon's death", fatal=False))
    return out


def _rcin_rule(s: DaemonSettings, n: int, i: int, value: float | None) -> Finding | None:
    channel = s.rc_channels[i] if i < len(s.rc_channels) else 9 + i
    want = ap.RCIN1 + channel - 1
    if value == want:
        return None
    return Finding(f"SERVO{n}_FUNCTION", value, f"{want} (RCIN{channel})",
                   f"we send thruster {i + 1} on RC channel {channel}; output {n} passes it "
                   f"through only as RCIN{channel}, not {function_name(value)}",
                   needs_reboot=True, needed_value=want)


# ---------------------------------------------------------------------- servo


def _servo(s: DaemonSettings, p: Mapping[str, float | None]) -> list[Finding]:
    return _outputs(s, p, _servo_rule)


def _servo_rule(s: DaemonSettings, n: int, _i: int, value: float | None) -> Finding | None:
    free = (ap.DISABLED, ap.RCPASSTHRU)
    if value is not None and (value in free or ap.RCIN1 <= value <= ap.RCIN16):
        return None
    if value is not None and ap.MOTOR1 <= value <= ap.MOTOR8:
        why = ("ArduSub refuses DO_SET_SERVO on a Motor output, with a STATUSTEXT for each "
               "refused command")
    else:
        why = f"ArduSub takes DO_SET_SERVO on output {n} only when nothing else drives it"
    return Finding(f"SERVO{n}_FUNCTION", value, "0 (Disabled), 1 (RCPassThru) or 51..66 (RCINn)",
                   why, needs_reboot=True, needed_value=ap.DISABLED)


# ---------------------------------------------------------------------- helpers


def _outputs(s: DaemonSettings, p: Mapping[str, float | None], rule: _Rule) -> list[Finding]:
    out = []
    for i, n in enumerate(s.thruster_outputs):
        finding = rule(s, n, i, p.get(f"SERVO{n}_FUNCTION"))
        if finding is not None:
            out.append(finding)
    return out


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-3 * max(1.0, abs(b))


def _number(v: float | None) -> str:
    if v is None:
        return "?"
    return str(int(v)) if float(v).is_integer() else f"{v:g}"


def _list(values: tuple[int, ...]) -> str:
    return ", ".join(str(v) for v in values)

