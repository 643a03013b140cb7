"""The files the package ships: the BlueROV2 vehicles, the T200 table, example configurations,
and ArduPilot SITL's submarine as a simulated plant (its geometry, thrust table and sim file).

The repository's ``config/`` holds the same files as the template for ``/etc`` (a test checks
that they agree); code that needs a default finds them here with `importlib.resources`, so an
installed package works from any directory. References between them (the daemon config's and
the simulation config's ``vehicle``, the vehicles' ``curve_table``) are relative, so they hold
here as they do in ``config/``.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from service.errors import ServiceError

__all__ = ["SHIPPED_FILES", "shipped_file"]

SHIPPED_FILES = (
    "bluerov2.yaml",
    "bluerov2_heavy.yaml",
    "daemon.yaml",
    "sim_bluerov2.yaml",
    "sim_sitl_vectored.yaml",
    "sim_sitl_vectored_6dof.yaml",
    "sitl-submarine-thrust.SOURCE.md",
    "sitl-submarine-thrust.csv",
    "sitl_vectored.yaml",
    "sitl_vectored_6dof.yaml",
    "t200-performance-10-20V.csv",
    "t200-performance-10-20V.SOURCE.md",
)


def shipped_file(name: str) -> Path:
    """The path of one shipped file (the daemon and the simulator read files by path)."""
    if name not in SHIPPED_FILES:
        raise ServiceError(f"no shipped file {name!r} (have {', '.join(SHIPPED_FILES)})")
    resource = resources.files(__name__) / name
    # an installed wheel is a directory tree; only a zipped import would give no file path
    if not isinstance(resource, Path):
        raise ServiceError(f"shipped file {name!r} is not on the file system ({resource})")
    return resource
