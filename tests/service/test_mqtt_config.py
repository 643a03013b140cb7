"""parse_mqtt_config and the password file."""

from __future__ import annotations

from pathlib import Path

import pytest

from service.config.mqtt_config import MqttConfig, parse_mqtt_config, read_password_file
from service.errors import ConfigError


def test_absent_section_is_disabled_defaults() -> None:
    cfg = parse_mqtt_config(None, "daemon.yaml")
    assert cfg == MqttConfig(source="daemon.yaml")
    assert not cfg.enabled and cfg.port == 1883 and cfg.telemetry_rate_hz == 10.0
    assert cfg.topic_prefix == "rov/{vehicle}/"


def test_full_section(tmp_path: Path) -> None:
    (tmp_path / "ca.pem").write_text("x")
    (tmp_path / "pw").write_text("secret\n")
    config_file = tmp_path / "daemon.yaml"
    cfg = parse_mqtt_config(
        {
            "enabled": True,
            "host": "broker.local",
            "tls": True,
            "ca_file": "ca.pem",
            "username": "rov1",
            "password_file": str(tmp_path / "pw"),
            "client_id": "rov1-alloc",
            "topic_prefix": "fleet/{vehicle}/",
            "telemetry_rate_hz": 2,
            "keepalive_s": 30,
            "queue_size": 8,
            "max_payload_bytes": 1024,
            "reconnect_min_s": 1,
            "reconnect_max_s": 60,
        },
        str(config_file),
    )
    assert cfg.enabled and cfg.tls and cfg.port == 8883  # the TLS port unless given
    assert cfg.ca_file == tmp_path / "ca.pem"  # relative to the config file
    assert cfg.telemetry_rate_hz == 2.0 and cfg.queue_size == 8
    assert cfg.source == str(config_file)


@pytest.mark.parametrize(
    ("raw", "key", "fragment"),
    [
        ({"enabled": "yes"}, "mqtt.enabled", "true or false"),
        ({"port": 0}, "mqtt.port", "[1, 65535]"),
        ({"port": 1883.0}, "mqtt.port", "integer"),
        ({"host": ""}, "mqtt.host", "non-empty"),
        ({"telemetry_rate_hz": 0}, "mqtt.telemetry_rate_hz", "(0, 50]"),
        ({"telemetry_rate_hz": float("nan")}, "mqtt.telemetry_rate_hz", "(0, 50]"),
        ({"queue_size": 0}, "mqtt.queue_size", "[1, "),
        ({"brokr": "x"}, "mqtt.brokr", "unknown key"),
        ({"ca_file": "/nonexistent/ca.pem", "tls": True}, "mqtt.ca_file", "no such file"),
        ({"topic_prefix": "rov/x"}, "mqtt.topic_prefix", "end with '/'"),
        ({"topic_prefix": "rov/+/"}, "mqtt.topic_prefix", "no + #"),
        ({"reconnect_min_s": 5, "reconnect_max_s": 1}, "mqtt.reconnect_max_s", ">="),
    ],
)
def test_bad_values_name_file_key_and_value(
    raw: dict[str, object], key: str, fragment: str
) -> None:
    with pytest.raises(ConfigError) as info:
        parse_mqtt_config(raw, "d.yaml")
    assert info.value.path == "d.yaml" and info.value.key == key
    assert fragment in info.value.reason


def test_not_a_mapping() -> None:
    with pytest.raises(ConfigError, match="mqtt: must be a mapping"):
        parse_mqtt_config(["x"], "d.yaml")  # type: ignore[arg-type]


def test_ca_file_without_tls_and_password_without_username(tmp_path: Path) -> None:
    f = tmp_path / "f"
    f.write_text("x")
    with pytest.raises(ConfigError, match="needs tls"):
        parse_mqtt_config({"ca_file": str(f)}, "d.yaml")
    with pytest.raises(ConfigError, match="needs username"):
        parse_mqtt_config({"password_file": str(f)}, "d.yaml")


def _with_password(tmp_path: Path, content: str, mode: int) -> MqttConfig:
    pw = tmp_path / "mqtt.pass"
    pw.write_text(content)
    pw.chmod(mode)
    return parse_mqtt_config({"username": "u", "password_file": str(pw)}, "d.yaml")


def test_password_first_line(tmp_path: Path) -> None:
    assert read_password_file(_with_password(tmp_path, "s3cret pass\nignored\n", 0o600)) == (
        "s3cret pass"
    )
    assert read_password_file(parse_mqtt_config({}, "d.yaml")) is None


@pytest.mark.parametrize("mode", [0o640, 0o604, 0o620])
def test_password_file_open_to_others_is_refused(tmp_path: Path, mode: int) -> None:
    cfg = _with_password(tmp_path, "secret\n", mode)
    with pytest.raises(ConfigError, match="open to group or others") as info:
        read_password_file(cfg)
    assert info.value.key == "mqtt.password_file"
    assert "secret" not in str(info.value)


def test_empty_password_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="empty"):
        read_password_file(_with_password(tmp_path, "\n", 0o600))
