"""The ``mqtt:`` section of the daemon's configuration, validated, and its secrets.

MQTT is off unless the section says ``enabled: true``. Keys (all optional)::

    mqtt:
      enabled: true
      host: broker.local          # default 127.0.0.1
      port: 8883                  # default 1883, or 8883 with tls
      tls: true                   # ssl.create_default_context(); verifies the broker's name
      ca_file: /etc/rovalloc/ca.pem       # extra CA bundle for tls (relative: to this file)
      username: rov1
      password_file: /etc/rovalloc/mqtt.pass   # first line; must not be readable by others
      client_id: rovalloc-rov1    # default rovalloc-<vehicle>
      topic_prefix: rov/{vehicle}/   # default; {vehicle} is the vehicle's name
      telemetry_rate_hz: 10       # (0, 50]
      keepalive_s: 15             # the broker declares us offline after 1.5 x this
      queue_size: 64              # outbound telemetry messages kept while disconnected
      max_payload_bytes: 65536    # larger tuning requests are refused
      reconnect_min_s: 0.5        # jittered exponential backoff between these
      reconnect_max_s: 30
"""

from __future__ import annotations

import os
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated

import pydantic.dataclasses
from pydantic import AfterValidator, Field, Strict, TypeAdapter, ValidationError

from service.config.declare import (
    BASE_DIR,
    SECTION,
    Flag,
    Number,
    RelativePath,
    Text,
    config_error,
)
from service.errors import ConfigError

__all__ = ["MqttConfig", "parse_mqtt_config", "read_password_file"]

_TLS_PORT = 8883
_PLAIN_PORT = 1883


def _no_nul(text: str) -> str:
    if "\0" in text:
        raise ValueError("must be a non-empty string")
    return text


def _existing_file(path: Path) -> Path:
    if not path.is_file():
        raise ValueError("no such file")
    return path


_Name = Annotated[Text, AfterValidator(_no_nul)]
_File = Annotated[RelativePath, AfterValidator(_existing_file)]


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class MqttConfig:
    """Validated MQTT settings (see the module docstring for the file format)."""

    enabled: Flag = Field(default=False, description="connect to a broker")
    host: _Name = Field(default="127.0.0.1", description="the broker's host name or address")
    port: Annotated[int, Strict()] = Field(
        default=_PLAIN_PORT, ge=1, le=65535,
        description="broker port (default 1883, 8883 with tls)")
    tls: Flag = Field(default=False, description="TLS, verifying the broker's name")
    ca_file: _File | None = Field(default=None, description="extra CA bundle for tls")
    username: _Name | None = Field(default=None, description="broker user name")
    password_file: _File | None = Field(
        default=None, description="file whose first line is the password (chmod 600)")
    client_id: _Name | None = Field(
        default=None, description="MQTT client id (default rovalloc-<vehicle>)")
    topic_prefix: _Name = Field(
        default="rov/{vehicle}/", description="topic prefix; {vehicle} is the vehicle's name")
    telemetry_rate_hz: Number = Field(
        default=10.0, gt=0.0, le=50.0, description="telemetry publication rate, Hz")
    keepalive_s: Annotated[int, Strict()] = Field(
        default=15, ge=5, le=3600,
        description="MQTT keepalive, s (the broker declares us offline after 1.5 x this)")
    queue_size: Annotated[int, Strict()] = Field(
        default=64, ge=1, le=100_000,
        description="outbound telemetry messages kept while disconnected")
    max_payload_bytes: Annotated[int, Strict()] = Field(
        default=65536, ge=64, le=16 * 1024 * 1024,
        description="larger tuning requests are refused, bytes")
    reconnect_min_s: Number = Field(
        default=0.5, ge=0.01, le=60.0, description="shortest reconnect backoff, s")
    reconnect_max_s: Number = Field(
        default=30.0, ge=0.01, le=3600.0, description="longest reconnect backoff, s")
    source: str = Field(
        default="<defaults>", description="the file these settings came from (not a key)")
    """The configuration file these settings came from (for error messages)."""


_SECTION = TypeAdapter(MqttConfig)


def parse_mqtt_config(raw: Mapping[str, object] | None, path: str, key: str = "mqtt") -> MqttConfig:
    """Validate the ``mqtt`` mapping of the file ``path``; None (section absent) -> disabled.

    Raises :class:`~service.errors.ConfigError` naming ``path``, ``mqtt.<key>`` and the value
    for unknown keys, wrong types and out-of-range values. Relative file names are resolved
    against the directory of ``path``. The password file is only checked for existence here;
    it is read (and its permissions checked) when the link starts.
    """
    if raw is None:
        return MqttConfig(source=path)
    if not isinstance(raw, Mapping):
        raise ConfigError(path, key, raw, "must be a mapping")
    if "source" in raw:  # a field of the settings, filled in here: not a key of the file
        raise ConfigError(path, f"{key}.source", raw["source"], "unknown key")
    given = {k: v for k, v in raw.items() if v is not None}  # null: the default
    if given.get("tls") is True and "port" not in given:
        given["port"] = _TLS_PORT
    try:
        cfg = _SECTION.validate_python({**given, "source": path},
                                       context={BASE_DIR: Path(path).parent})
    except ValidationError as exc:
        raise config_error(exc, path, MqttConfig, key) from exc
    if cfg.ca_file is not None and not cfg.tls:
        raise ConfigError(path, f"{key}.ca_file", str(cfg.ca_file), "needs tls: true")
    if cfg.password_file is not None and cfg.username is None:
        raise ConfigError(path, f"{key}.password_file", str(cfg.password_file), "needs username")
    if cfg.reconnect_max_s < cfg.reconnect_min_s:
        raise ConfigError(
            path, f"{key}.reconnect_max_s", cfg.reconnect_max_s, "must be >= reconnect_min_s"
        )
    prefix = cfg.topic_prefix
    if not prefix.endswith("/") or any(c in prefix for c in "+#\0") or prefix.startswith("/"):
        raise ConfigError(
            path, f"{key}.topic_prefix", prefix, "must end with '/', not start with '/', no + #"
        )
    return cfg


def read_password_file(config: MqttConfig) -> str | None:
    """The password (first line of ``password_file``), or None when none is configured.

    Refused, like a key file, when the file is accessible by group or others (chmod 600).
    """
    path = config.password_file
    if path is None:
        return None
    key = "mqtt.password_file"
    try:
        with open(path, encoding="utf-8") as handle:
            mode = os.fstat(handle.fileno()).st_mode
            if mode & (stat.S_IRWXG | stat.S_IRWXO):
                raise ConfigError(
                    config.source,
                    key,
                    str(path),
                    f"mode {mode & 0o777:o} is open to group or others (chmod 600)",
                )
            lines = handle.read(4096).splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(config.source, key, str(path), f"cannot read: {exc}") from exc
    if not lines or not lines[0]:
        raise ConfigError(config.source, key, str(path), "first line (the password) is empty")
    return lines[0]
