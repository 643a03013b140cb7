"""The page's routes: static files, the live stream, parameters, set-up, thruster test, dives.

Every action that moves a thruster or changes the autopilot (the thruster test, the set-up's
``--apply``) needs ``"confirm": true`` in its request (the page asks first), can be turned off
on the command line, and is judged again by the daemon or the autopilot (arming, preflight,
bounds): the page adds refusals, never permissions. With an access token every ``/api/``
request must carry it (header ``X-Rovalloc-Token`` or ``?token=``). Every POST must carry a
JSON body, so that another web site open in the pilot's browser cannot send one (`_cross_site`).
"""

from __future__ import annotations

import asyncio
import dataclasses
import hmac
import json
import math
import sys
from collections.abc import AsyncIterator
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from mavlink_bridge import mavlink2
from service import version
from service.daemon.dive_log import dive_files
from service.daemon.live_view import LiveSample
from service.daemon.motor_test import MAX_DURATION_S
from service.web.http import Request, Response, json_nulls, json_response
from service.web.link import DaemonLink

__all__ = ["WebApp", "WebSettings", "register_service"]

_STATIC = {"/": ("index.html", "text/html; charset=utf-8"),
           "/app.js": ("app.js", "text/javascript; charset=utf-8"),
           "/style.css": ("style.css", "text/css; charset=utf-8")}
_STREAM_HZ = 20.0
_SETUP_TIMEOUT_S = 60.0


@dataclass(frozen=True)
class WebSettings:
    """What the page may do and where its files are."""

    config_path: Path
    autopilot_url: str | None = None  # for the set-up table (None: not shown)
    status_file: Path | None = None  # the daemon's status file (preflight findings, dives)
    token: str | None = None
    allow_motor_test: bool = True
    allow_apply: bool = True
    mqtt: bool = True  # read the daemon's MQTT telemetry when its config enables MQTT


def register_service() -> dict[str, Any]:
    """What BlueOS's helper reads from every port it finds listening (``GET /register_service``,
    the fields of BlueOS's ``ServiceMetadata``): the menu entry of the page. Every URL of the
    page is relative, so BlueOS may serve it under its own path (``works_in_relative_paths``)."""
    return {"name": "ROV thrust allocator", "description": "Live allocation, tuning, the vehicle, "
            "autopilot set-up, thruster test and dive log of rov-thrust-allocator",
            "icon": "mdi-fan", "company": "rov-thrust-allocator", "version": version(),
            "webpage": "", "api": "", "new_page": False, "works_in_relative_paths": True}


def _cross_site(request: Request) -> Response | None:
    """Refuse an action another web site's page could make the pilot's browser send: only a
    JSON body is taken, and a browser sends a cross-site JSON request only after a CORS
    preflight, which this server never grants (the origin is not compared: behind BlueOS's
    proxy the page's origin is BlueOS's)."""
    kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if kind != "application/json":
        return _error(415, "actions take a JSON body (Content-Type: application/json)")
    return None


def _error(status: int, text: str) -> Response:
    return json_response({"ok": False, "error": text}, status)


def sample_json(sample: LiveSample | None) -> dict[str, Any] | None:
    """A live sample as the page reads it."""
    return None if sample is None else dataclasses.asdict(sample)


class WebApp:
    """Request handler over one `DaemonLink`."""

    def __init__(self, link: DaemonLink, settings: WebSettings, vehicle: dict[str, Any],
                 params: dict[str, list[dict[str, Any]]], watch: Any = None) -> None:
        """``watch``: a `service.mqtt.watch.TelemetryWatch` of the daemon's telemetry, or None."""
        self.link = link
        self.watch = watch
        self.settings = settings
        self.vehicle = vehicle
        self.param_groups = params
        self.param_specs = {e["name"]: e for group in params.values() for e in group}
        self._setup_lock = asyncio.Lock()
        self._encoded: tuple[int, bytes] = (-1, b"")

    # ------------------------------------------------------------------ dispatch

    async def handle(self, request: Request) -> Response:
        """Answer one request."""
        if request.path in _STATIC and request.method == "GET":
            name, content_type = _STATIC[request.path]
            body = resources.files("service.web").joinpath("static", name).read_bytes()
            return Response(200, body, content_type, {"Cache-Control": "no-cache"})
        if request.path == "/register_service" and request.method == "GET":
            return json_response(register_service())
        if not request.path.startswith("/api/"):
            return _error(404, f"no page {request.path[:80]}")
        if request.method == "POST" and (refused := _cross_site(request)) is not None:
            return refused
        token = self.settings.token
        if token is not None:
            given = request.headers.get("x-rovalloc-token") or request.query.get("token", "")
            if not hmac.compare_digest(given.encode(), token.encode()):
                return _error(401, "access token missing or wrong")
        route = (request.method, request.path)
        if route == ("GET", "/api/info"):
            return json_response(self.info())
        if route == ("GET", "/api/live"):
            return json_response({"connected": self.link.connected,
                                  "sample": sample_json(self.link.sample)})
        if route == ("GET", "/api/live/stream"):
            return Response(200, stream=self.live_stream)
        if route == ("GET", "/api/status"):
            return json_response(self.status())
        if route == ("GET", "/api/params"):
            return json_response({"values": self.link.params, "count": self.link.param_count})
        if route == ("POST", "/api/params"):
            return await self.set_param(request)
        if route == ("GET", "/api/setup"):
            return await self.setup(apply=False)
        if route == ("POST", "/api/setup/apply"):
            return await self.apply(request)
        if route == ("POST", "/api/motor-test"):
            return await self.motor_test(request)
        if route == ("GET", "/api/dives"):
            return json_response({"dives": self.dives()})
        if request.method == "GET" and request.path.startswith("/api/dives/"):
            return self.dive_file(request.path.removeprefix("/api/dives/"))
        return _error(404 if request.method in ("GET", "POST") else 405,
                      f"no route {request.method[:8]} {request.path[:80]}")

    # ------------------------------------------------------------------ reading

    def info(self) -> dict[str, Any]:
        """Everything the page needs once: vehicle, parameter table, what it may do."""
        return {"vehicle": self.vehicle, "param_groups": self.param_groups,
                "actions": {"motor_test": self.settings.allow_motor_test,
                            "apply": self.settings.allow_apply and
                            self.settings.autopilot_url is not None},
                "setup": self.settings.autopilot_url is not None,
                "motor_test_max_s": MAX_DURATION_S, "live_rate_hz": _STREAM_HZ}

    def status(self) -> dict[str, Any]:
        """The daemon's preflight, warnings, failsafe action, supply and assists: from its
        status file when the page has one, else from its MQTT telemetry (when enabled and
        fresh); and the last STATUSTEXTs."""
        out: dict[str, Any] = {"connected": self.link.connected,
                               "texts": [dataclasses.asdict(t) for t in self.link.texts]}
        data: dict[str, Any] = {}
        path = self.settings.status_file
        if path is not None:
            try:
                data = json.loads(path.read_text())
            except (OSError, ValueError):
                data = {}
            out["source"] = "status file"
        if self.watch is not None:
            out["mqtt"] = {"connected": self.watch.connected, "state": self.watch.state}
            if not data and (fresh := self.watch.fresh()) is not None:
                data = fresh
                out["source"] = "mqtt"
        if data:
            for key in ("preflight", "warnings", "failsafe_action", "supply", "assist"):
                out[key] = data.get(key)
        return out

    def _encoded_sample(self) -> bytes:
        """The latest sample as the stream sends it, encoded once for every open stream."""
        count = self.link.samples
        if self._encoded[0] != count:
            data = {"connected": True, "sample": sample_json(self.link.sample)}
            self._encoded = (count, json.dumps(json_nulls(data)).encode())
        return self._encoded[1]

    async def live_stream(self) -> AsyncIterator[bytes]:
        """The live samples at most at `_STREAM_HZ`, each sent once (none while none come)."""
        wake = asyncio.Event()
        self.link.listeners.append(lambda _s: wake.set())
        listener = self.link.listeners[-1]
        try:
            while True:
                try:
                    await asyncio.wait_for(wake.wait(), 1.0)
                except TimeoutError:
                    yield json.dumps({"connected": False}).encode()
                    continue
                wake.clear()
                yield self._encoded_sample()
                await asyncio.sleep(1.0 / _STREAM_HZ / 2)
        finally:
            self.link.listeners.remove(listener)

    # ------------------------------------------------------------------ actions

    async def set_param(self, request: Request) -> Response:
        """``{"name": str, "value": number}``: range-checked against the metadata, then
        PARAM_SET; done only when the daemon's PARAM_VALUE carries the value."""
        try:
            body = request.json()
            name, value = body["name"], body["value"]
        except (ValueError, KeyError, TypeError) as exc:
            return _error(400, f"expected {{\"name\": ..., \"value\": ...}}: {exc}")
        spec = self.param_specs.get(name) if isinstance(name, str) else None
        if spec is None:
            return _error(422, f"no parameter {str(name)[:20]!r}")
        if isinstance(value, bool) or not isinstance(value, int | float) \
                or not math.isfinite(value):
            return _error(422, f"{name}: value must be a number, got {str(value)[:20]}")
        if not spec["min"] <= value <= spec["max"]:
            return _error(422, f"{name}: out of range [{spec['min']:g}, {spec['max']:g}], "
                               f"got {value:g}")
        if spec.get("decimalPlaces") == 0 and value != int(value):
            return _error(422, f"{name}: must be a whole number, got {value:g}")
        outcome = await self.link.set_param(name, float(value))
        if outcome.value is None:
            return _error(504, f"{name}: no PARAM_VALUE from the daemon")
        done = math.isclose(outcome.value, float(value), rel_tol=1e-6, abs_tol=1e-6)
        reason = None if done else (outcome.reason or "refused by the daemon")
        return json_response({"ok": done, "name": name, "value": outcome.value,
                              "reason": reason}, 200 if done else 409)

    def _refusal(self, request: Request, allowed: bool, what: str) -> Response | None:
        if not allowed:
            return _error(403, f"{what} is turned off for this page")
        try:
            body = request.json()
        except ValueError as exc:
            return _error(400, str(exc))
        if not isinstance(body, dict) or body.get("confirm") is not True:
            return _error(400, f"{what} needs \"confirm\": true")
        return None

    async def motor_test(self, request: Request) -> Response:
        """``{"thruster": n, "percent": p, "duration_s": s, "confirm": true}`` → DO_MOTOR_TEST
        to the daemon, which judges it (disarmed only, ≤ 2 s)."""
        if (refused := self._refusal(request, self.settings.allow_motor_test,
                                     "the thruster test")) is not None:
            return refused
        body = request.json()
        try:
            params = [float(body["thruster"]), float(mavlink2.MOTOR_TEST_THROTTLE_PERCENT),
                      float(body["percent"]), float(body.get("duration_s", 1.0)), 0.0, 0.0]
        except (KeyError, TypeError, ValueError) as exc:
            return _error(400, f"expected thruster, percent, duration_s: {exc}")
        seen = len(self.link.texts)
        result = await self.link.command(mavlink2.MAV_CMD_DO_MOTOR_TEST, params)
        await asyncio.sleep(0.05)
        words = [t.text for t in list(self.link.texts)[seen:] if "Thruster test" in t.text]
        if result is None:
            return _error(504, "no answer from the daemon")
        ok = result == mavlink2.MAV_RESULT_ACCEPTED
        return json_response({"ok": ok, "result": result,
                              "text": words[-1] if words else None}, 200 if ok else 409)

    async def setup(self, *, apply: bool) -> Response:
        """Run `rovalloc setup-autopilot` (the same command, so the same table)."""
        url = self.settings.autopilot_url
        if url is None:
            return _error(404, "no autopilot link given (rovalloc web --autopilot)")
        argv = [sys.executable, "-m", "service.cli.main", "setup-autopilot", "--config",
                str(self.settings.config_path), "--autopilot", url]
        if apply:
            argv.append("--apply")
        async with self._setup_lock:
            proc = await asyncio.create_subprocess_exec(
                *argv, stdin=asyncio.subprocess.DEVNULL, stdout=asyncio.subprocess.PIPE,
                stderr=asyncio.subprocess.PIPE)
            try:
                out, err = await asyncio.wait_for(proc.communicate(), _SETUP_TIMEOUT_S)
            except TimeoutError:
                proc.kill()
                return _error(504, "setup-autopilot did not finish")
        return json_response({"ok": proc.returncode == 0, "exit": proc.returncode,
                              "applied": apply, "table": out.decode(errors="replace"),
                              "errors": err.decode(errors="replace")})

    async def apply(self, request: Request) -> Response:
        """``--apply`` behind a confirmation, only while the daemon says it is disarmed."""
        allowed = self.settings.allow_apply and self.settings.autopilot_url is not None
        if (refused := self._refusal(request, allowed, "applying the set-up")) is not None:
            return refused
        sample = self.link.sample
        if sample is None or not self.link.connected:
            return _error(409, "refused: no live frame from the daemon (is it running?)")
        if sample.armed:
            return _error(409, "refused: the vehicle is armed; disarm first")
        return await self.setup(apply=True)

    # ------------------------------------------------------------------ dives

    def _dive_dir(self) -> Path | None:
        path = self.settings.status_file
        return None if path is None else path.parent / "dives"

    def dives(self) -> list[dict[str, Any]]:
        """The recorded dives, newest first."""
        folder = self._dive_dir()
        if folder is None:
            return []
        out = []
        for path in reversed(dive_files(folder)):
            tlog = path.with_suffix(".tlog")
            out.append({"name": path.name, "bytes": path.stat().st_size,
                        "mtime": path.stat().st_mtime,
                        "tlog": tlog.name if tlog.is_file() else None})
        return out

    def dive_file(self, name: str) -> Response:
        """One dive's CSV or telemetry log (a download); only names the log lists."""
        folder = self._dive_dir()
        known = {n for d in self.dives() for n in (d["name"], d["tlog"]) if n}
        if folder is None or name not in known:
            return _error(404, f"no dive {name[:60]!r}")
        body = (folder / name).read_bytes()
        kind = "text/csv; charset=utf-8" if name.endswith(".csv") else "application/octet-stream"
        return Response(200, body, kind, {"Content-Disposition": f'attachment; filename="{name}"'})

