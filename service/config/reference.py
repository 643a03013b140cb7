"""The reference of the daemon configuration, generated from its declarations.

`config_reference()` renders `docs/config-reference.md` (`make config-reference`): one table per
section with each key's type, default, bounds and description, read from the pydantic JSON
schema of the same dataclasses that validate the file (`allocator.declare_reference`), so the
document cannot drift from what the daemon accepts (a test compares the committed file with a
fresh rendering).
"""

from __future__ import annotations

from pathlib import Path

from allocator.declare_reference import render_reference, write_reference
from service.config.daemon_config import FullStick, ServiceConfig
from service.config.pilot_controls import GainConfig

__all__ = ["config_reference", "write_config_reference"]

_HEADER = """\
# Daemon configuration reference

Generated from the declarations in `service/config/daemon_config.py` and
`service/config/mqtt_config.py` by `make config-reference`; do not edit by hand. Every key is
optional except `vehicle`; an unknown key, a wrong type or a value out of bounds stops the daemon
with one line naming the file, the key and the value. Relative paths are relative to the file's
directory. A key that seeds a tunable parameter is bounded by that parameter's range.
"""

# sections the file spells differently from the field they fill
_NESTED: dict[tuple[str, str], type] = {("pilot", "full_stick"): FullStick,
                                         ("pilot", "gain"): GainConfig}
# filled in by the loader, refused in the file (the top level's `source`: `skip`)
_NOT_KEYS = frozenset({("mqtt", "source")})


def config_reference() -> str:
    """The Markdown reference of every key of the daemon configuration file."""
    return render_reference(_HEADER, ServiceConfig, nested=_NESTED, not_keys=_NOT_KEYS,
                            skip=frozenset({"source"}))


def write_config_reference(path: Path) -> None:
    """Write the reference to `path` (the repository's `docs/config-reference.md`)."""
    write_reference(path, config_reference())


if __name__ == "__main__":
    import sys

    write_config_reference(Path(sys.argv[1]) if len(sys.argv) > 1 else
                           Path("docs/config-reference.md"))
