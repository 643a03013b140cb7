"""docs/parameters.md is what the parameter declarations say today, and says it of every one."""

from __future__ import annotations

import re
from pathlib import Path

from service.assist import PARAM_IDS
from service.params.assist_params import assist_param_specs
from service.params.metadata import specs_for
from service.params.reference import group_of, parameter_reference, split_unit

REPO = Path(__file__).resolve().parents[2]
COMMITTED = REPO / "docs" / "parameters.md"
DAEMON_YAML = REPO / "config" / "daemon.yaml"
ROW = re.compile(r"^\| `([A-Z0-9_]+)` \| (.+?) \| (.+?) \| (\S+) \.\. (\S+) \| (\S+) \|", re.M)


def test_committed_reference_is_what_the_declarations_generate() -> None:
    assert COMMITTED.read_text(encoding="utf-8") == parameter_reference(specs_for(DAEMON_YAML)), (
        "docs/parameters.md is stale: run `make param-metadata` and commit it")


def test_every_parameter_has_one_row_with_its_range_and_default() -> None:
    specs = specs_for(DAEMON_YAML)
    rows = {m[0]: m for m in ROW.findall(COMMITTED.read_text(encoding="utf-8"))}
    assert len(specs) == len(rows) > 90  # 55 for the daemon with six thrusters, the assists' 46
    assert {s.name for s in assist_param_specs()} <= set(rows)
    for spec in specs:
        name, meaning, unit, low, high, default = rows[spec.name]
        assert meaning and unit
        assert float(low.replace("−", "-")) == float(f"{spec.min_value:.6g}"), name
        assert float(high.replace("−", "-")) == float(f"{spec.max_value:.6g}"), name
        assert float(default.replace("−", "-")) == float(f"{spec.default:.6g}"), name
        assert group_of(spec.name) != "Other", name


def test_every_assist_gain_says_what_it_does_and_its_unit() -> None:
    by_name = {s.name: s for s in specs_for(DAEMON_YAML)}
    for field, param_id in PARAM_IDS.items():
        meaning, unit = split_unit(by_name[param_id].description)
        assert field not in meaning, f"{param_id}: describe it in service/params/assist_params.py"
        assert unit, param_id


def test_units_are_split_from_the_description() -> None:
    assert split_unit("Pilot-input failsafe timeout, s") == ("Pilot-input failsafe timeout", "s")
    assert split_unit("Heading hold: integral gain, N·m/(rad·s)") == (
        "Heading hold: integral gain", "N·m/(rad·s)")
    # a comma inside the meaning is not a unit
    assert split_unit("swings beyond the bound, in a row, that trip") == (
        "swings beyond the bound, in a row, that trip", "")
