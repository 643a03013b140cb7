"""Press edges of the daemon's buttons: once per press, never while held, no duplicates or
bounces, nothing from a pilot's first frame; and the button configuration."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from service.config.daemon_config import load_service_config
from service.config.pilot_controls import DEFAULT_BUTTONS, ButtonFunction
from service.errors import ConfigError
from service.pilot.buttons import ButtonEdges, owned_mask

F = ButtonFunction
PILOT = (255, 190)


def _edges() -> ButtonEdges:
    return ButtonEdges({11: F.GAIN_UP, 12: F.GAIN_DOWN, 20: F.ARM})


def test_a_press_acts_once_however_long_it_is_held() -> None:
    edges = _edges()
    assert edges.presses(PILOT, 0, 0, 0.0, first=True) == []
    assert edges.presses(PILOT, 1, 1 << 11, 0.02, first=False) == [F.GAIN_UP]
    held = [edges.presses(PILOT, seq, 1 << 11, 0.02 * seq, first=False) for seq in range(2, 30)]
    assert held == [[]] * 28
    assert edges.presses(PILOT, 30, 0, 0.6, first=False) == []  # released
    assert edges.presses(PILOT, 31, 1 << 11, 0.62, first=False) == [F.GAIN_UP]  # pressed again
    assert edges.counters.presses == 2


def test_buttons2_and_several_at_once_in_button_order() -> None:
    edges = ButtonEdges({3: F.MODE_STABILIZE, 11: F.GAIN_UP, 20: F.ARM})
    edges.presses(PILOT, 0, 0, 0.0, first=True)
    bits = 1 << 20 | 1 << 11 | 1 << 5 | 1 << 3  # 5 is not the daemon's
    assert edges.presses(PILOT, 1, bits, 0.1, first=False) == [F.MODE_STABILIZE, F.GAIN_UP,
                                                               F.ARM]


@pytest.mark.parametrize("pair", [(F.ARM, F.DISARM), (F.GAIN_UP, F.GAIN_DOWN),
                                  (F.MODE_MANUAL, F.MODE_DEPTH_HOLD)])
def test_opposite_functions_in_one_frame_do_nothing(pair: tuple[ButtonFunction, ...]) -> None:
    edges = ButtonEdges({1: pair[0], 2: pair[1], 9: F.RESERVED})
    edges.presses(PILOT, 0, 0, 0.0, first=True)
    assert edges.presses(PILOT, 1, 0b1000000110, 0.1, first=False) == []  # e.g. 0xFFFF garbage
    assert edges.counters.conflicts == 1 and edges.counters.presses == 0
    assert edges.presses(PILOT, 2, 0b10, 0.5, first=False) == []  # still held: no press
    assert edges.presses(PILOT, 3, 0, 0.6, first=False) == []
    assert edges.presses(PILOT, 4, 0b10, 0.9, first=False) == [pair[0]]  # alone: a press


def test_duplicates_and_bounces_do_not_press_again() -> None:
    edges = _edges()
    edges.presses(PILOT, 0, 0, 0.0, first=True)
    assert edges.presses(PILOT, 1, 1 << 11, 1.0, first=False) == [F.GAIN_UP]
    assert edges.presses(PILOT, 2, 0, 1.02, first=False) == []
    assert edges.presses(PILOT, 2, 1 << 11, 1.03, first=False) == []  # seq 2 again: a duplicate
    assert edges.counters.duplicates == 1
    assert edges.presses(PILOT, 3, 1 << 11, 1.05, first=False) == []  # 50 ms after: a bounce
    assert edges.counters.bounces == 1
    assert edges.presses(PILOT, 4, 0, 1.2, first=False) == []
    assert edges.presses(PILOT, 5, 1 << 11, 1.3, first=False) == [F.GAIN_UP]  # 300 ms: a press


def test_first_frame_and_a_new_pilot_only_set_what_is_held() -> None:
    edges = _edges()
    assert edges.presses(PILOT, 7, 1 << 20, 0.0, first=True) == []  # held while connecting
    assert edges.counters.held_at_start == 1
    assert edges.presses(PILOT, 8, 1 << 20, 0.5, first=False) == []  # still the same hold
    assert edges.presses((255, 191), 1, 1 << 11, 0.6, first=False) == []  # another station
    assert edges.presses((255, 191), 2, 1 << 11 | 1 << 12, 0.7, first=False) == [F.GAIN_DOWN]
    # after a silence (failsafe) the frame is a first one again, whatever it holds
    assert edges.presses((255, 191), 3, 0, 2.0, first=True) == []
    assert edges.presses((255, 191), 4, 1 << 12, 2.2, first=False) == [F.GAIN_DOWN]


def test_the_default_mapping_takes_ardusubs_own_mode_and_gain_buttons() -> None:
    # ArduSub/joystick.cpp default_js_buttons: 1 manual, 2 depth hold, 3 stabilize,
    # 11 gain_inc, 12 gain_dec; arm (6) and disarm (4) stay the autopilot's
    assert dict(DEFAULT_BUTTONS) == {1: F.MODE_MANUAL, 2: F.MODE_DEPTH_HOLD,
                                     3: F.MODE_STABILIZE, 11: F.GAIN_UP, 12: F.GAIN_DOWN}
    assert owned_mask(DEFAULT_BUTTONS) == 0b1_1000_0000_1110
    assert not owned_mask(DEFAULT_BUTTONS) & (1 << 4 | 1 << 6)


def _load(tmp_path: Path, pilot: object) -> object:
    path = tmp_path / "daemon.yaml"
    path.write_text(yaml.safe_dump({"vehicle": "v.yaml", "pilot": pilot}), encoding="utf-8")
    return load_service_config(path).pilot


def test_button_configuration_is_checked(tmp_path: Path) -> None:
    pilot = _load(tmp_path, {"buttons": {4: "disarm", 31: "reserved"}})
    assert dict(pilot.buttons) == {4: F.DISARM, 31: F.RESERVED}  # type: ignore[attr-defined]
    assert dict(_load(tmp_path, {"buttons": {}}).buttons) == {}  # type: ignore[attr-defined]
    with pytest.raises(ConfigError, match=r"pilot\.buttons: button numbers must be whole "
                                          r"numbers 0\.\.31 .*got \{32: 'arm'\}"):
        _load(tmp_path, {"buttons": {32: "arm"}})
    with pytest.raises(ConfigError, match=r"pilot\.buttons: button numbers"):
        _load(tmp_path, {"buttons": {"11": "gain_up"}})  # a string is not a number
    with pytest.raises(ConfigError, match=r"pilot\.buttons: must be one of .*got 'lights'"):
        _load(tmp_path, {"buttons": {7: "lights"}})
    with pytest.raises(ConfigError, match=r"pilot\.buttons: must be a mapping"):
        _load(tmp_path, {"buttons": [11, 12]})
    with pytest.raises(ConfigError, match=r"pilot\.gain\.max: must be in \[0\.2, 1\] "
                                          r"\(the range of parameter JS_GAIN_MAX\)"):
        _load(tmp_path, {"gain": {"max": 1.5}})
    with pytest.raises(ConfigError, match=r"pilot\.gain: min 0\.6 exceeds max 0\.5"):
        _load(tmp_path, {"gain": {"min": 0.6, "max": 0.5}})


def test_the_configured_mapping_is_frozen_and_hashable(tmp_path: Path) -> None:
    pilot: Any = _load(tmp_path, {"buttons": {12: "gain_down", 4: "disarm"}})
    assert list(pilot.buttons) == [4, 12]  # in button order
    assert hash(pilot) == hash(_load(tmp_path, {"buttons": {4: "disarm", 12: "gain_down"}}))
    with pytest.raises(TypeError):
        pilot.buttons[5] = F.ARM
