"""The configuration is declared once: every key has a description, the file's shape is the
configuration itself, and a value out of bounds is refused when built in code too."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import get_type_hints

import pytest
from pydantic import ValidationError

from service.config.daemon_config import (
    OutputConfig,
    PilotConfig,
    ServiceConfig,
    load_service_config,
)
from service.config.mqtt_config import MqttConfig
from service.errors import ConfigError


def _sections() -> dict[str, type]:
    hints = get_type_hints(ServiceConfig)
    return {name: kind for name, kind in hints.items()
            if isinstance(kind, type) and dataclasses.is_dataclass(kind)}


def test_the_file_fills_the_configuration_directly(tmp_path: Path) -> None:
    sections = _sections()
    assert len(sections) >= 11
    built = ServiceConfig(source="x", vehicle=tmp_path / "v.yaml")
    for name, kind in sections.items():
        assert getattr(built, name) == kind(), name
    path = tmp_path / "daemon.yaml"
    path.write_text("vehicle: v.yaml\n", encoding="utf-8")
    loaded = load_service_config(path)
    assert loaded.source == str(path)
    assert loaded.vehicle_path == tmp_path.resolve() / "v.yaml"
    assert all(getattr(loaded, name) == kind() for name, kind in sections.items()
               if name != "mqtt")


def test_source_is_not_a_key_of_the_file(tmp_path: Path) -> None:
    path = tmp_path / "daemon.yaml"
    path.write_text("vehicle: v.yaml\nsource: elsewhere\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"daemon.yaml: source: unknown key, got 'elsewhere'"):
        load_service_config(path)


def test_mqtt_is_a_typed_section_always_present(tmp_path: Path) -> None:
    assert _sections()["mqtt"] is MqttConfig
    path = tmp_path / "daemon.yaml"
    path.write_text("vehicle: v.yaml\n", encoding="utf-8")
    assert load_service_config(path).mqtt == MqttConfig(source=str(path))  # off
    path.write_text("vehicle: v.yaml\nmqtt:\n  enabled: true\n  port: 1884\n", encoding="utf-8")
    mqtt = load_service_config(path).mqtt
    assert (mqtt.enabled, mqtt.port, mqtt.source) == (True, 1884, str(path))
    path.write_text("vehicle: v.yaml\nmqtt:\n  enabled: yes please\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"daemon.yaml: mqtt.enabled: must be true or false"):
        load_service_config(path)


def test_every_key_is_described() -> None:
    for kind in _sections().values():
        for name, info in kind.__pydantic_fields__.items():  # type: ignore[attr-defined]
            assert info.description, f"{kind.__name__}.{name}"


def test_sections_built_in_code_are_validated() -> None:
    with pytest.raises(ValidationError):
        OutputConfig(rate_hz=0.5)  # OUT_RATE_HZ starts at 1
    with pytest.raises(ValidationError):
        PilotConfig(gcs_system_ids=())
    assert dataclasses.replace(OutputConfig(), rate_hz=100.0).rate_hz == 100.0
