"""Assembling the simulator's ArduSub from the sim config and the autopilot options.

Parameters start from ArduSub's defaults (``MAV_SYSID`` from ``options.system_id``), then the
sim config's ``autopilot.params``, then ``options.override_timeout_s`` as
``RC_OVERRIDE_TIME``, then ``options.params``. The file system MAVLink FTP serves holds the
scripts folders ``scripts/`` (SITL) and ``APM/scripts`` (a board's SD card); "installing" the
script puts a ``rovalloc.lua`` in ``scripts/``, as an upload would.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from simulator.ardusub import (
    SCRIPT_DIRS,
    SCRIPT_NAME,
    ArduSubVehicle,
    IdNames,
    ScriptModel,
    ardusub_param_specs,
    script_param_specs,
)
from simulator.base.params import ParamError, ParamStore
from simulator.config import SimConfig
from simulator.ftp import DirectoryFileSystem, FileSystem, FtpServer, MemoryFileSystem
from simulator.param_protocol import ParamServer

if TYPE_CHECKING:
    from simulator.autopilot import AutopilotOptions

__all__ = ["ArduSubParts", "build_ardusub", "script_installed"]

_PLACEHOLDER = b"-- rovalloc.lua, installed by the simulator (its contract is modelled)\n"


@dataclass(frozen=True)
class ArduSubParts:
    """The pieces of one simulated ArduSub."""

    params: ParamStore
    vehicle: ArduSubVehicle
    script: ScriptModel
    param_server: ParamServer
    fs: FileSystem
    ftp: FtpServer


def script_installed(fs: FileSystem) -> bool:
    """True when a scripts folder holds ``rovalloc.lua``."""
    return any(fs.stat(f"{d}/{SCRIPT_NAME}") is not None for d in SCRIPT_DIRS)


def build_ardusub(config: SimConfig, options: AutopilotOptions,
                  send: Callable[[Any], None]) -> ArduSubParts:
    """The ArduSub of ``config`` and ``options``; ``send`` publishes to every peer.

    Raises:
        ValueError: a parameter name or value the simulated ArduSub does not take.
    """
    ap = config.autopilot
    ids = IdNames.legacy() if options.legacy_id_names else IdNames()
    script_specs = script_param_specs(options.script_version)
    params = ParamStore([*ardusub_param_specs(options.system_id, ids), *script_specs],
                        absent=[spec.name for spec in script_specs])
    settings = dict(ap.params)
    if options.override_timeout_s is not None:
        settings["RC_OVERRIDE_TIME"] = options.override_timeout_s
    settings.update(options.params)
    for name, value in settings.items():
        try:
            params.preset(name, value)
        except ParamError as exc:
            raise ValueError(f"simulated ArduSub: {exc}") from exc
    root = options.ftp_root if options.ftp_root is not None else ap.ftp_root
    fs: FileSystem = (MemoryFileSystem(SCRIPT_DIRS) if root is None
                      else DirectoryFileSystem(root, SCRIPT_DIRS))
    install = ap.script if options.script_installed is None else options.script_installed
    if install and not script_installed(fs):
        path = f"{SCRIPT_DIRS[0]}/{SCRIPT_NAME}"
        fs.create(path, truncate=True)
        fs.write(path, 0, _PLACEHOLDER)
    script = ScriptModel(params, send, lambda: script_installed(fs), own_id=ids.own,
                         version=options.script_version)
    receiver = ap.rc_receiver if options.rc_receiver is None else options.rc_receiver
    vehicle = ArduSubVehicle(params, send, ids=ids, receiver=receiver,
                             armed=options.start_armed, script=script)
    return ArduSubParts(params, vehicle, script, ParamServer(params, send), fs, FtpServer(fs))
