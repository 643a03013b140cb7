"""Rate-limited logging for lines that untrusted network input can trigger.

A flood of garbage datagrams must not flood the journal: each distinct key logs at most
once per interval, and the next line it logs says how many were suppressed meanwhile.
"""

from __future__ import annotations

import logging
import time

__all__ = ["RateLimitedLog"]


class RateLimitedLog:
    """Log through ``logger`` at most once per ``interval_s`` per key."""

    def __init__(self, logger: logging.Logger, interval_s: float = 5.0) -> None:
        self._logger = logger
        self._interval_s = interval_s
        # key -> (monotonic time of the last line, lines suppressed since then)
        self._state: dict[str, tuple[float, int]] = {}

    def log(self, level: int, key: str, fmt: str, *args: object, exc_info: bool = False) -> None:
        """Log ``fmt % args`` unless ``key`` was logged less than ``interval_s`` ago."""
        now = time.monotonic()
        last = self._state.get(key)
        if last is not None and now - last[0] < self._interval_s:
            self._state[key] = (last[0], last[1] + 1)
            return
        suppressed = last[1] if last is not None else 0
        self._state[key] = (now, 0)
        if len(self._state) > 256:
            # keys come from a small fixed set in practice; this only guards against misuse
            self._state = {key: (now, 0)}
        if suppressed:
            fmt = f"{fmt} (%d similar suppressed)"
            args = (*args, suppressed)
        self._logger.log(level, fmt, *args, exc_info=exc_info)
