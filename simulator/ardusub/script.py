"""Our autopilot script ``rovalloc.lua`` as the simulator models it: its contract, not its Lua.

The contract is docs/autopilot-script.md. The script runs only when, at (re)boot,
``SCR_ENABLE`` is 1 and ``rovalloc.lua`` is in the scripts folder (``scripts/`` beside SITL,
``/APM/scripts`` on a board). Running, it:

- adds its ``RVA_*`` parameters (kept across reboots; absent while it does not run), sets
  ``RVA_VER`` and says ``rovalloc.lua <version> running``;
- sees every RC_CHANNELS_OVERRIDE before ArduSub's own handler does. A frame from any sender
  but (``RVA_SYSID`` or, when 0, ``MAV_SYSID``; ``RVA_COMPID``) is ignored (counted). From
  that sender the **whole frame is refused** (counted in ``RVA_BAD``, at most one STATUSTEXT
  per second saying why) when its target is not (``MAV_SYSID``, 0 or 1), a commanded
  ``chanN_raw`` (0, 65534, 65535 = no command) lies outside ``RVA_PWM_MIN..RVA_PWM_MAX`` or on
  an output outside ``RVA_OUT_MASK``, or ``chan17/18_raw`` is not 0 or 65535. Otherwise each
  commanded output N is held at its value for ``RVA_HOLD_MS`` (``set_output_pwm_chan_timeout``);
- when no valid frame that commands an output has come for ``RVA_HOLD_MS``, says the commands
  lapsed and, with ``RVA_FALLBACK`` 0, holds every output it drove at ``RVA_NEUTRAL``,
  refreshing the hold, until commands resume (said too); with 1 it stops writing and
  ArduSub's own mixer takes the Motor outputs back as each hold expires;
- writes nothing before its first valid frame (and says which sender it took);
- sends NAMED_VALUE_FLOAT ``RVA_RX`` and ``RVA_BAD`` (frames applied / refused) once a second.

All times are simulation seconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mavlink_bridge import mavlink2, named_value_float, statustext
from mavlink_bridge.counters import Counters
from simulator.ardusub.params import SERVO_OUTPUTS
from simulator.ardusub.servo_outputs import ServoOutputs
from simulator.base.params import ParamSpec, ParamStore, ParamType

__all__ = [
    "SCRIPT_DIRS",
    "SCRIPT_NAME",
    "SCRIPT_VERSION",
    "ScriptCounters",
    "ScriptModel",
    "script_param_specs",
]

SCRIPT_NAME = "rovalloc.lua"
SCRIPT_DIRS = ("scripts", "APM/scripts")  # SITL, board (SD card)
SCRIPT_VERSION = 1.0
_NO_COMMAND = (0, 0xFFFE, 0xFFFF)
_REPORT_INTERVAL_S = 1.0
_TAG = "rovalloc"  # STATUSTEXT prefix: texts stay within one 50-character message


def script_param_specs(version: float = SCRIPT_VERSION) -> list[ParamSpec]:
    """The script's parameter table (Lua parameters are floats)."""
    f32 = ParamType.REAL32
    return [
        ParamSpec("RVA_VER", f32, version),
        ParamSpec("RVA_SYSID", f32, 0),
        ParamSpec("RVA_COMPID", f32, 191),
        ParamSpec("RVA_HOLD_MS", f32, 200),
        ParamSpec("RVA_FALLBACK", f32, 0),
        ParamSpec("RVA_PWM_MIN", f32, 1100),
        ParamSpec("RVA_PWM_MAX", f32, 1900),
        ParamSpec("RVA_NEUTRAL", f32, 1500),
        ParamSpec("RVA_OUT_MASK", f32, 63),
    ]


@dataclass
class ScriptCounters(Counters):
    """Frames the script saw (kept across reboots)."""

    applied: int = 0  # RVA_RX
    refused: int = 0  # RVA_BAD
    ignored: int = 0  # other senders
    lapses: int = 0


class ScriptModel:
    """The script on one autopilot; :meth:`boot` decides whether it runs."""

    def __init__(self, params: ParamStore, send: Callable[[Any], None],
                 installed: Callable[[], bool], *, own_id: str = "MAV_SYSID",
                 version: float = SCRIPT_VERSION) -> None:
        """``installed()`` tells whether the script file is in a scripts folder now."""
        self.params = params
        self.counters = ScriptCounters()
        self.version = version
        self.running = False
        self._send = send
        self._installed = installed
        self._own_id = own_id
        self._names = [spec.name for spec in script_param_specs(version)]
        self._reset(0.0)

    def _reset(self, now_s: float) -> None:
        self._driven: set[int] = set()
        self._last_valid_s = -math.inf
        self._lapsed = False
        self._first_seen = False
        self._refusal_said_s = -math.inf
        self._report_s = now_s

    def boot(self, now_s: float) -> None:
        """(Re)boot: run if SCR_ENABLE was 1 at boot and the file is installed."""
        self._reset(now_s)
        self.running = self.params.in_force("SCR_ENABLE") == 1 and self._installed()
        if not self.running:
            self.params.hide(self._names)
            return
        self.params.show(self._names)
        self.params.preset("RVA_VER", self.version)
        self._say(f"{SCRIPT_NAME} {self.version:g} running")

    def _p(self, name: str) -> float:
        return self.params.get(name)

    def _say(self, text: str, severity: int = mavlink2.MAV_SEVERITY_INFO) -> None:
        for msg in statustext(text, severity):
            self._send(msg)

    def _refuse(self, reason: str, now_s: float) -> bool:
        self.counters.refused += 1
        if now_s - self._refusal_said_s >= 1.0:
            self._refusal_said_s = now_s
            self._say(f"{_TAG}: refused: {reason}", mavlink2.MAV_SEVERITY_WARNING)
        return False

    def on_rc_override(self, msg: Any, now_s: float, servos: ServoOutputs) -> bool:
        """One RC_CHANNELS_OVERRIDE; True when it was a valid frame of ours."""
        if not self.running:
            return False
        own = int(self.params.in_force(self._own_id))
        sysid = int(self._p("RVA_SYSID")) or own
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        if source != (sysid, int(self._p("RVA_COMPID"))):
            self.counters.ignored += 1
            return False
        if msg.target_system != own or msg.target_component not in (0, 1):
            return self._refuse(f"target {msg.target_system}/{msg.target_component}, "
                                f"not {own}/1", now_s)
        low, high = self._p("RVA_PWM_MIN"), self._p("RVA_PWM_MAX")
        mask = int(self._p("RVA_OUT_MASK"))
        commands: dict[int, int] = {}
        for n in range(1, SERVO_OUTPUTS + 1):
            value = int(getattr(msg, f"chan{n}_raw", 0))
            if value in _NO_COMMAND:
                continue
            if not low <= value <= high:
                return self._refuse(f"chan{n} {value} outside {low:g}..{high:g}", now_s)
            if not mask >> (n - 1) & 1:
                return self._refuse(f"chan{n} not in RVA_OUT_MASK {mask}", now_s)
            commands[n] = value
        for n in (17, 18):
            if int(getattr(msg, f"chan{n}_raw", 0)) not in (0, 0xFFFF):
                return self._refuse(f"chan{n} must be 0 or 65535", now_s)
        self.counters.applied += 1
        if not commands:
            return True
        until_s = now_s + self._p("RVA_HOLD_MS") / 1000.0
        for n, value in commands.items():
            servos.hold(n, value, until_s)
        self._driven.update(commands)
        self._last_valid_s = now_s
        if not self._first_seen:
            self._first_seen = True
            self._say(f"{_TAG}: commands from {source[0]}/{source[1]}")
        if self._lapsed:
            self._lapsed = False
            self._say(f"{_TAG}: commands resumed")
        return True

    def update(self, now_s: float, servos: ServoOutputs) -> None:
        """One script loop: expiry, fallback, reports."""
        if not self.running:
            return
        hold_s = self._p("RVA_HOLD_MS") / 1000.0
        fallback_neutral = int(self._p("RVA_FALLBACK")) == 0
        # the same sum as each hold's end: the fallback takes over in the step the holds end
        if self._driven and not self._lapsed and now_s >= self._last_valid_s + hold_s:
            self._lapsed = True
            self.counters.lapses += 1
            where = "neutral" if fallback_neutral else "ArduSub"
            self._say(f"{_TAG}: commands lapsed: {where}",
                      mavlink2.MAV_SEVERITY_WARNING)
        if self._lapsed and fallback_neutral:
            neutral = int(self._p("RVA_NEUTRAL"))
            for n in sorted(self._driven):
                servos.hold(n, neutral, now_s + hold_s)
        if now_s - self._report_s >= _REPORT_INTERVAL_S:
            self._report_s = now_s
            time_ms = round(now_s * 1000.0)
            self._send(named_value_float("RVA_RX", self.counters.applied, time_boot_ms=time_ms))
            self._send(named_value_float("RVA_BAD", self.counters.refused, time_boot_ms=time_ms))
