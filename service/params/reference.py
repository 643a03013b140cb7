"""The parameter reference (`docs/parameters.md`), generated from the parameter declarations.

The same declarations (`service.params.table.build_specs` of the shipped daemon config, whose
vehicle gives the thruster rows) produce the ground-station metadata
(`config/rovalloc-params.json`, `service.params.metadata`) and this document, so the two cannot
disagree (a test compares the committed file with a fresh rendering; `make param-metadata`
writes both). A declaration's unit is the last comma-separated part of its description when that
part is a unit; the meaning is the rest; "—" is a number without a unit (an enumeration, a
count, an exponent).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

from service.params.registry import ParamSpec

__all__ = ["GROUPS", "parameter_reference", "split_unit", "write_parameter_reference"]

#: Heading of each section and the names it holds (first match wins; order of the document).
GROUPS: tuple[tuple[str, re.Pattern[str]], ...] = (
    ("Allocation", re.compile(r"ALLOC_|SCALE_")),
    ("Pilot sticks and gain", re.compile(r"PILOT_|SLEW_|JS_GAIN_")),
    ("Failsafe", re.compile(r"FS_")),
    ("Output", re.compile(r"OUT_")),
    ("Supply voltage and battery", re.compile(r"SUPPLY_V$|BATT_")),
    ("Thrusters (one set per thruster of the vehicle file)", re.compile(r"THR\d+_|MOT\d+_")),
    ("Oscillation guard of the assists", re.compile(r"AS_GUARD")),
    ("Pilot assists: mode, loop gains, stick shaping", re.compile(r"AS_")),
)

# Units a description may end with (", s"); "fraction" is a part of a whole, 0..1.
_UNITS = frozenset({
    "N", "N·m", "s", "Hz", "V", "m", "rad", "m/s", "rad/s", "m/s²", "rad/s²", "fraction",
    "full sticks/s",
    "N/m", "N/(m·s)", "N·s/m", "N·m/rad", "N·m/(rad·s)", "N·m·s/rad",
})

_HEADER = """\
# Parameter reference

Generated from the parameter declarations (`service/params/`) by `make param-metadata`, from the
same source as the ground-station metadata `config/rovalloc-params.json`; do not edit by hand.
The daemon is MAVLink component 191; every parameter is REAL32 (an enumeration or a count is a
whole number), changes apply live, persist in the parameter file, and go through one validator
whether they come from MAVLink `PARAM_SET` or MQTT `tuning/set`. A value outside its range is
refused, never clamped. The thruster rows and the defaults are those of the shipped
`config/daemon.yaml` and its vehicle (the standard BlueROV2); `rovalloc param-metadata --config
FILE` describes another configuration. How to tune, and what the less obvious parameters do:
[tuning.md](tuning.md).
"""


def split_unit(description: str) -> tuple[str, str]:
    """(meaning, unit or "") of a declaration's description."""
    head, sep, tail = description.rpartition(", ")
    if sep and tail in _UNITS:
        return head, tail
    return description, ""


def _num(value: float) -> str:
    text = f"{value:.6g}"
    return text.replace("-", "−") if text.startswith("-") else text


def _values(spec: ParamSpec) -> str:
    if spec.choices is not None:
        return ", ".join(f"{_num(code)} {label}" for code, label in sorted(spec.choices.items()))
    return "whole numbers" if spec.integer else ""


def _row(spec: ParamSpec) -> str:
    meaning, unit = split_unit(spec.description)
    cells = (f"`{spec.name}`", meaning.replace("|", "\\|"), unit or "—",
             f"{_num(spec.min_value)} .. {_num(spec.max_value)}", _num(spec.default),
             _values(spec))
    return "| " + " | ".join(cells) + " |"


def group_of(name: str) -> str:
    """The section heading of parameter ``name``; "Other" when no group claims it."""
    return next((title for title, pattern in GROUPS if pattern.match(name)), "Other")


def parameter_reference(specs: Sequence[ParamSpec]) -> str:
    """The Markdown reference of these declarations: one table per group, declaration order."""
    titles = [title for title, _ in GROUPS] + ["Other"]
    by_group: dict[str, list[ParamSpec]] = {title: [] for title in titles}
    for spec in specs:
        by_group[group_of(spec.name)].append(spec)
    parts = [_HEADER, f"{len(specs)} parameters.\n"]
    for title in titles:
        members = by_group[title]
        if not members:
            continue
        parts.append(f"## {title}\n\n| id | meaning | unit | range | default | values |\n"
                     "|---|---|---|---|---|---|\n" + "\n".join(_row(s) for s in members) + "\n")
    return "\n".join(parts)


def write_parameter_reference(path: Path, daemon_config: Path) -> None:
    """Write the reference of the daemon run with ``daemon_config`` to ``path``."""
    from service.params.metadata import specs_for

    path.write_text(parameter_reference(specs_for(daemon_config)), encoding="utf-8")


if __name__ == "__main__":
    import sys

    write_parameter_reference(Path(sys.argv[1]) if len(sys.argv) > 1 else
                              Path("docs/parameters.md"), Path("config/daemon.yaml"))
