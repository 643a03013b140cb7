"""Observable daemon state: its own counters and the `--status-file` JSON.

The status file is rewritten every second (temp file + rename, so a reader never sees half a
file) and once more on exit. Its top-level keys:

``version`` (the daemon's release), ``pid``, ``time_unix``, ``uptime_s``, ``armed``,
``failsafe``, ``output_mode``, ``stopping``;
``autopilot``: its HEARTBEATs (``heartbeat`` "never" / "ok" / "lost", ``heartbeat_age_s``,
``losses``);
``warnings``: start-up conditions the pilot was told of (e.g. a parameter file whose directory
is missing, so every parameter is at its default);
``preflight``: the autopilot check (``state`` waiting/reading/passed/refused, ``refusal``,
``findings`` each with parameter, found, needed, reason, fatal, needs_reboot, text);
``autopilot``: its armed bit, the rc_override source system, servo outputs open to
DO_SET_SERVO, MANUAL_CONTROL passed on;
``links.gcs`` / ``links.autopilot``: ``local_address`` [host, port], ``peers`` and the link's
`LinkCounters` (datagrams, received, bad_frames, rejected_sender, rejected_signature, sent,
send_errors, forwarded, handler_errors, evicted_peers, expired_peers); ``daemon``: `DaemonCounters`;
``pilot``: the stick counters, the pilot gain in force (``gain``, ``gain_limits``), the
daemon's buttons (``buttons``: number -> function) and their press counters;
``pilot_order``: the pilot's command-bearing frames dropped as older than or a copy of one
applied from the same sender, and the streams started afresh (`service.pilot.ordering`);
``output``, ``params``: the counters of those parts; ``allocator``: the modes in
force (thrusters enabled and reversed); ``supply``: the supply voltage in use, its source
(config / telemetry / fallback), the filtered battery measurement and
`service.daemon.battery.BatteryCounters`; ``command``: the command now sent (thrust_n, pwm_us,
command_norm, scale, feasible); ``failsafe_action``: FS_ACTION's action, whether it holds depth
now, FS_HOLD_S;
``assist``: the pilot assist mode, depth, depth and heading targets, stream requests sent,
``guard`` (the oscillation guard: ``enabled``, ``trips`` per axis depth/roll/pitch/yaw, ``tripped``
the axis of the trip in force or null, ``last_axis``, ``last_criterion``, ``last_age_s``,
``last_time_unix`` of the latest trip, null before one).
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mavlink_bridge import MavlinkEndpoint
from mavlink_bridge.counters import Counters
from mavlink_bridge.ratelimit import RateLimitedLog
from service import version
from service.atomic_file import write_json_atomic

if TYPE_CHECKING:
    from service.daemon.control import ThrustControl
    from service.daemon.daemon import Daemon
    from service.mqtt.link import MqttLink

_log = logging.getLogger(__name__)

__all__ = ["DaemonCounters", "daemon_status", "links_status", "log_counters", "make_mqtt_link",
           "write_daemon_status", "write_status_file"]


@dataclass
class DaemonCounters(Counters):
    """Events of the daemon's own logic (plain ints, bumped on the hot path)."""

    manual_control: int = 0  # MANUAL_CONTROL accepted
    manual_wrong_target: int = 0  # MANUAL_CONTROL for another system
    manual_wrong_sender: int = 0  # MANUAL_CONTROL from a system not in gcs_system_ids
    stale_input: int = 0  # MANUAL_CONTROL older than the failsafe timeout on arrival: dropped
    manual_other_pilot: int = 0  # MANUAL_CONTROL from another ground station than the active one
    control_wrong_sender: int = 0  # COMMAND_LONG / PARAM_* to us from a system not in it
    allocation_errors: int = 0  # allocate() raised: neutral sent instead
    failsafe_events: int = 0  # pilot-input failsafe entered
    arm_commands: int = 0
    arm_refused: int = 0  # arm/disarm with param1 other than 0 or 1
    arm_denied: int = 0  # arm refused by the autopilot preflight
    unsupported_commands: int = 0  # COMMAND_LONG to us that we do not implement
    rebuilds: int = 0  # allocator rebuilt after a parameter change
    rebuild_failures: int = 0


def links_status(endpoints: Iterable[MavlinkEndpoint]) -> dict[str, Any]:
    """The ``links`` field: each open link's address, peers and counters, by name."""
    return {
        endpoint.name: {
            "local_address": list(endpoint.local_address),
            "peers": len(endpoint.peers),
            **endpoint.counters.as_dict(),
        }
        for endpoint in endpoints
        if not endpoint.closed
    }


def write_status_file(path: Path, status: dict[str, Any]) -> None:
    """Atomically replace `path` with `status` as JSON (raises OSError, ValueError).

    Not fsynced: it is rewritten every second from the event loop (see `write_atomic`).
    """
    write_json_atomic(path, status, durable=False)


def daemon_status(daemon: Daemon) -> dict[str, Any]:
    """The state written to the status file (`Daemon.status`)."""
    control = daemon.control
    link = daemon.link.status()
    return {
        "version": version(),
        "pid": os.getpid(),
        "time_unix": time.time(),
        "uptime_s": daemon.clock() - daemon.started_s,
        "armed": control.arming.armed,
        "failsafe": control.failsafe,
        "stopping": daemon.stopping,
        "warnings": list(daemon.warnings),
        "output_mode": daemon.config.output.mode.value,
        "preflight": link["preflight"],
        # what the link knows (armed, ids) and whether its heartbeat still comes
        "autopilot": {**link["autopilot"], **daemon.autopilot_heartbeat()},
        "links": links_status(daemon.endpoints()),
        "daemon": control.counters.as_dict(),
        "pilot": {**control.pilot.counters.as_dict(), **daemon.link.buttons.status()},
        "pilot_order": control.order.counters.as_dict(),
        "output": control.output.counters.as_dict(),
        "params": daemon.params.counters.as_dict(),
        "mqtt": daemon.mqtt_counters,
        "assist": control.assists.status(),
        **control_status(control),
    }


def control_status(control: ThrustControl) -> dict[str, Any]:
    """The ``allocator`` (modes in force), ``supply`` (the voltage in use and its source),
    ``command`` (now sent) and ``failsafe_action`` (what the failsafe does, whether it holds
    depth now) fields."""
    cmd, spec = control.command, control.spec
    return {
        "allocator": {
            "feasibility": spec.feasibility.value,
            "distribution": spec.distribution.value,
            "supply_voltage_v": spec.supply_voltage_v,
            "enabled": list(spec.enabled),
            "reversed": list(spec.reversed),
            "compensate_coupling": spec.compensate_coupling,
            "direction_policy": spec.direction_policy.value,
        },
        "supply": control.battery.status(),
        "command": {
            "thrust_n": [float(v) for v in cmd.thrust_n],
            "pwm_us": [int(v) for v in cmd.pwm_us],
            "command_norm": [float(v) for v in cmd.command_norm],
            "scale": float(cmd.scale),
            "subsystem_scales": {
                sub.name: float(v)
                for sub, v in zip(control.vehicle.subsystems, cmd.subsystem_scales, strict=True)
            },
            "feasible": bool(cmd.feasible),
        },
        "failsafe_action": {"action": control.fs.action.value, "holding": control.fs.active,
                            "hold_s": control.fs.hold_s},
    }


def write_daemon_status(daemon: Daemon, log: RateLimitedLog) -> None:
    """`daemon_status` into the configured status file, if any (a failure is logged through
    ``log``, the daemon's own rate limit)."""
    path: Path | None = daemon.config.telemetry.status_file
    if path is None:
        return
    try:
        write_status_file(path, daemon.status())
    except (OSError, ValueError) as exc:
        log.log(logging.WARNING, "status", "cannot write status file %s: %s", path, exc)


def log_counters(status: dict[str, Any]) -> None:
    """The counters of a status, as one log line."""
    keys = ("links", "daemon", "pilot", "pilot_order", "output", "params")
    counters = {k: status[k] for k in keys}
    counters["assist_guard_trips"] = status["assist"]["guard"]["trips"]
    _log.info("counters %s", json.dumps(counters, separators=(",", ":")))


def make_mqtt_link(daemon: Daemon) -> MqttLink | None:
    """The daemon's MQTT link, None when MQTT is not enabled."""
    cfg = daemon.config.mqtt
    if not cfg.enabled:
        return None
    # aiomqtt is imported only when MQTT is enabled: the daemon must start fast
    from service.mqtt.link import MqttLink

    return MqttLink(cfg, daemon.registry, daemon.telemetry, daemon.vehicle.name)
