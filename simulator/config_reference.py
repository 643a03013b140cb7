"""The reference of the simulation file, generated from its declarations.

`sim_config_reference()` renders `docs/sim-config-reference.md` (`make config-reference`) from
the dataclasses of `simulator.sim_file` that validate the file (`allocator.declare_reference`);
a test compares the committed file with a fresh rendering.
"""

from __future__ import annotations

from pathlib import Path

from allocator.declare_reference import render_reference, write_reference
from simulator.sim_file import SimFile

__all__ = ["sim_config_reference"]

_HEADER = """\
# Simulation file reference

Generated from the declarations in `simulator/sim_file.py` by `make config-reference`; do not
edit by hand. Every key is optional except `vehicle` and `body`; an unknown key, a wrong type or
a value out of bounds stops the simulator with one line naming the file, the key and the value.
Relative paths are relative to the file's directory. Beyond each key: every DOF has some linear
or quadratic damping, `timing.telemetry_rate_hz` divides `timing.physics_rate_hz` a whole number
of times, the initial pitch is within ±80°, the `plant:` variation leaves a positive volume and
`plant.thrust_scale_by_thruster` gives one scale per thruster of the vehicle file.
"""


def sim_config_reference() -> str:
    """The Markdown reference of every key of the simulation file."""
    return render_reference(_HEADER, SimFile)


if __name__ == "__main__":
    import sys

    write_reference(Path(sys.argv[1]) if len(sys.argv) > 1 else
                    Path("docs/sim-config-reference.md"), sim_config_reference())
