"""Where the daemon has MQTT on, the page reads its telemetry there: the preflight findings,
warnings and failsafe action without the daemon's status file (a page away from the vehicle)."""

from __future__ import annotations

import json
import time
import urllib.request
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tests.support.brokers import MosquittoBroker
from tests.support.procs import DaemonProcess
from tests.web.web_helpers import start_web, stop_web, web_argv


def _status(url: str) -> dict[str, Any]:
    with urllib.request.urlopen(url + "api/status", timeout=5) as reply:
        data: dict[str, Any] = json.loads(reply.read())
    return data


def test_the_page_reads_the_daemon_over_mqtt_without_its_status_file(
        start: Callable[..., DaemonProcess], mosquitto_broker: MosquittoBroker,
        tmp_path: Path) -> None:
    daemon = start({"mqtt": {"enabled": True, "host": mosquitto_broker.host,
                             "port": mosquitto_broker.port, "topic_prefix": "webtest/{vehicle}/",
                             "reconnect_min_s": 0.1, "reconnect_max_s": 0.5}})
    argv = web_argv(daemon.config_path, daemon.gcs_address, daemon.status_path)
    argv.remove("--status-file")
    argv.remove(str(daemon.status_path))
    web, url = start_web(argv, tmp_path)
    try:
        # The preflight moves on (waiting, then passed) while the page listens: wait until the
        # page tells the state the daemon's own status file has, read each time afresh.
        deadline = time.monotonic() + 15.0
        status = _status(url)
        while not (status.get("source") == "mqtt" and status.get("preflight")
                   and status["preflight"]["state"] == daemon.status()["preflight"]["state"]):
            assert time.monotonic() < deadline, (status, daemon.status()["preflight"])
            time.sleep(0.2)
            status = _status(url)
    finally:
        stop_web(web)
    assert status["mqtt"] == {"connected": True, "state": "online"}
    assert status["preflight"]["state"] in {"waiting", "reading", "passed", "refused"}
    assert status["failsafe_action"]["action"] == "neutral"
