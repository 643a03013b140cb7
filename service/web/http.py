"""A small HTTP/1.1 server on asyncio streams: what the vehicle's page needs and no more.

One request per connection (``Connection: close``), bounded everywhere: the request head
(`MAX_HEAD_BYTES`, `HEAD_TIMEOUT_S`), the body (`MAX_BODY_BYTES`), the connections
(`MAX_CONNECTIONS`; over it: 503 at once) and the event streams (`MAX_STREAMS`). A stream
(Server-Sent Events) never queues for a reader that does not read: a sample is skipped while
the socket's buffer holds more than `STREAM_BUFFER_BYTES`, and a reader that took nothing for
`STREAM_STALL_S` is dropped. Nothing here can reach the daemon: the worst a browser can do
is use this process's CPU.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import parse_qs, urlsplit

from mavlink_bridge.ratelimit import RateLimitedLog

__all__ = ["HttpServer", "Request", "Response", "json_nulls", "json_response"]

MAX_HEAD_BYTES = 8192
MAX_BODY_BYTES = 65536
HEAD_TIMEOUT_S = 5.0
MAX_CONNECTIONS = 128
MAX_STREAMS = 32
STREAM_BUFFER_BYTES = 65536
STREAM_STALL_S = 10.0
_REASONS = {200: "OK", 400: "Bad Request", 401: "Unauthorized", 403: "Forbidden",
            404: "Not Found", 405: "Method Not Allowed", 409: "Conflict",
            413: "Payload Too Large", 422: "Unprocessable Content", 431: "Header Too Large",
            500: "Internal Server Error", 503: "Service Unavailable", 504: "Gateway Timeout"}
_log = logging.getLogger(__name__)


@dataclass
class Request:
    """A parsed request: method, path, query (first value per key), headers (lower-case)."""

    method: str
    path: str
    query: dict[str, str]
    headers: dict[str, str]
    body: bytes = b""

    def json(self) -> Any:
        """The body as JSON (raises ValueError with the reason)."""
        try:
            return json.loads(self.body.decode("utf-8"))
        except UnicodeDecodeError as exc:
            raise ValueError("body is not UTF-8") from exc
        except json.JSONDecodeError as exc:
            raise ValueError(f"body is not JSON: {exc.msg}") from exc


@dataclass
class Response:
    """A whole response, or an event stream when ``stream`` is set (its items are sent as
    ``data:`` events)."""

    status: int = 200
    body: bytes = b""
    content_type: str = "text/plain; charset=utf-8"
    headers: dict[str, str] = field(default_factory=dict)
    stream: Callable[[], AsyncIterator[bytes]] | None = None


def json_response(data: Any, status: int = 200) -> Response:
    """A JSON response (NaN and infinity as null)."""
    text = json.dumps(json_nulls(data), allow_nan=False, default=str)
    return Response(status, text.encode(), "application/json")


def json_nulls(data: Any) -> Any:
    """``data`` with NaN and infinity as None (JSON null), containers copied."""
    if isinstance(data, float):
        return data if data == data and abs(data) != float("inf") else None
    if isinstance(data, dict):
        return {k: json_nulls(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [json_nulls(v) for v in data]
    return data


Handler = Callable[[Request], Awaitable[Response]]


class HttpServer:
    """Serves `handler` on host:port; `start()`, `close()`."""

    def __init__(self, handler: Handler, host: str, port: int) -> None:
        self.handler = handler
        self.host, self.port = host, port
        self.connections = 0
        self.streams = 0
        self.counters: dict[str, int] = {"requests": 0, "refused_busy": 0, "bad_requests": 0,
                                         "stream_skipped": 0, "stream_dropped": 0}
        self._server: asyncio.Server | None = None
        self._open: set[asyncio.StreamWriter] = set()
        self._rl = RateLimitedLog(_log, 10.0)

    async def start(self) -> tuple[str, int]:
        """Listen; returns the bound address (port 0: the OS chose one)."""
        self._server = await asyncio.start_server(self._serve, self.host, self.port,
                                                  limit=MAX_HEAD_BYTES)
        host, port = self._server.sockets[0].getsockname()[:2]
        return host, port

    def close(self) -> None:
        """Stop listening and cut every open connection."""
        if self._server is not None:
            self._server.close()
        for writer in list(self._open):
            writer.transport.abort()

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.connections += 1
        self._open.add(writer)
        try:
            if self.connections > MAX_CONNECTIONS:
                self.counters["refused_busy"] += 1
                await _write(writer, Response(503, b"too many connections, try again\n"))
                return
            request = await self._read(reader, writer)
            if request is None:
                return
            self.counters["requests"] += 1
            try:
                response = await self.handler(request)
            except Exception:
                self._rl.log(logging.ERROR, "handler", "handler failed: %s %s", request.method,
                             request.path, exc_info=True)
                response = Response(500, b"internal error (logged)\n")
            if response.stream is None:
                await _write(writer, response)
            elif self.streams >= MAX_STREAMS:
                self.counters["refused_busy"] += 1
                await _write(writer, Response(503, b"too many live views open\n"))
            else:
                await self._stream(writer, response)
        except (ConnectionError, TimeoutError, asyncio.IncompleteReadError):
            pass
        except asyncio.CancelledError:
            # the process is stopping and cuts the connection: end quietly (the streams'
            # server logs a cancelled connection handler as an error)
            pass
        finally:
            self.connections -= 1
            self._open.discard(writer)
            writer.close()
            with contextlib.suppress(Exception):
                await asyncio.wait_for(writer.wait_closed(), 1.0)

    async def _read(self, reader: asyncio.StreamReader,
                    writer: asyncio.StreamWriter) -> Request | None:
        try:
            async with asyncio.timeout(HEAD_TIMEOUT_S):
                head = await reader.readuntil(b"\r\n\r\n")
        except (asyncio.LimitOverrunError, ValueError):
            await self._bad(writer, 431, "request head too large")
            return None
        except asyncio.IncompleteReadError:
            return None
        lines = head.decode("latin-1").split("\r\n")
        parts = lines[0].split(" ")
        if len(parts) != 3 or not parts[2].startswith("HTTP/1."):
            await self._bad(writer, 400, "not an HTTP/1.x request line")
            return None
        headers: dict[str, str] = {}
        for line in lines[1:]:
            if line:
                name, sep, value = line.partition(":")
                if not sep:
                    await self._bad(writer, 400, f"bad header line {line[:40]!r}")
                    return None
                headers[name.strip().lower()] = value.strip()
        try:
            length = int(headers.get("content-length", "0"))
        except ValueError:
            await self._bad(writer, 400, "bad Content-Length")
            return None
        if length < 0 or length > MAX_BODY_BYTES:
            await self._bad(writer, 413, f"body over {MAX_BODY_BYTES} bytes")
            return None
        async with asyncio.timeout(HEAD_TIMEOUT_S):
            body = await reader.readexactly(length) if length else b""
        url = urlsplit(parts[1])
        query = {k: v[0] for k, v in parse_qs(url.query).items()}
        return Request(parts[0].upper(), url.path, query, headers, body)

    async def _bad(self, writer: asyncio.StreamWriter, status: int, reason: str) -> None:
        self.counters["bad_requests"] += 1
        await _write(writer, json_response({"ok": False, "error": reason}, status))

    async def _stream(self, writer: asyncio.StreamWriter, response: Response) -> None:
        assert response.stream is not None
        self.streams += 1
        try:
            writer.write(_head(response.status, "text/event-stream",
                               {"Cache-Control": "no-store", **response.headers}, None))
            transport = writer.transport
            stalled_s = 0.0
            loop = asyncio.get_running_loop()
            async for item in response.stream():
                if transport.is_closing():
                    return
                if transport.get_write_buffer_size() > STREAM_BUFFER_BYTES:
                    self.counters["stream_skipped"] += 1
                    now = loop.time()
                    stalled_s = stalled_s or now
                    if now - stalled_s > STREAM_STALL_S:
                        self.counters["stream_dropped"] += 1
                        transport.abort()
                        return
                    continue
                stalled_s = 0.0
                writer.write(b"data: " + item + b"\n\n")
        finally:
            self.streams -= 1


def _head(status: int, content_type: str, headers: dict[str, str], length: int | None) -> bytes:
    lines = [f"HTTP/1.1 {status} {_REASONS.get(status, 'Status')}",
             f"Content-Type: {content_type}", "Connection: close",
             "X-Content-Type-Options: nosniff"]
    if length is not None:
        lines.append(f"Content-Length: {length}")
    lines += [f"{k}: {v}" for k, v in headers.items()]
    return ("\r\n".join(lines) + "\r\n\r\n").encode("latin-1")


async def _write(writer: asyncio.StreamWriter, response: Response) -> None:
    writer.write(_head(response.status, response.content_type, response.headers,
                       len(response.body)) + response.body)
    async with asyncio.timeout(STREAM_STALL_S):
        await writer.drain()
