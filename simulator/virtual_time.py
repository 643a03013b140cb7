"""An asyncio event loop whose clock is the simulation's: it never waits, it jumps.

`VirtualTimeLoop.time()` is simulated time. When the loop has nothing ready it would sleep until
its next timer; this loop moves its clock to that timer instead, and runs it at once. Everything
that takes its time from the loop (``asyncio.sleep``, ``call_later``, timeouts) and every
component given ``loop.time`` as its clock then runs on one clock, as fast as the machine can
compute: the daemon's output deadlines, failsafe timeout and assists' loop, the simulator's
physics, a scripted pilot. Peers talk over an in-memory network (`mavlink_bridge.memory`);
a real socket would see the clock run away from it.

Work handed to an executor (``run_in_executor``, ``asyncio.to_thread``: the daemon's allocator
rebuild) runs inline and takes no simulated time, so a run is the same on a busy machine as on
an idle one. A thread that posts back with ``call_soon_threadsafe`` still wakes the loop.
"""

from __future__ import annotations

import asyncio
import contextvars
import selectors
import time
from collections.abc import Callable
from concurrent.futures import Executor
from typing import TypeVar, TypeVarTuple, Unpack

__all__ = ["VirtualTimeLoop"]

_T = TypeVar("_T")
_Ts = TypeVarTuple("_Ts")
# asyncio's clock resolution (BaseEventLoop: that of the monotonic clock)
_RESOLUTION_S = time.get_clock_info("monotonic").resolution
_DEADLOCK_S = 10.0  # wall clock
_START_S = 1000.0  # away from zero: "never happened" is 0.0 in several components


class _JumpingSelector(selectors.DefaultSelector):
    """Polls the real descriptors without waiting; a wait becomes a jump of the loop's clock."""

    def __init__(self) -> None:
        super().__init__()
        self.loop: VirtualTimeLoop | None = None

    def select(self, timeout: float | None = None) -> list[tuple[selectors.SelectorKey, int]]:
        ready = super().select(0)
        if ready or self.loop is None:
            return ready
        if timeout is None:
            # no timer at all: only another thread can wake the loop (its self-pipe); one that
            # stays silent this long never will
            ready = super().select(_DEADLOCK_S)
            if not ready:
                raise RuntimeError(f"virtual time: nothing scheduled, nothing ready and no "
                                   f"thread woke the loop in {_DEADLOCK_S:.0f} s")
            return ready
        self.loop.advance(timeout)
        return ready


class VirtualTimeLoop(asyncio.SelectorEventLoop):
    """A selector event loop on simulated time (seconds, starting at ``start_s``)."""

    def __init__(self, start_s: float = _START_S) -> None:
        selector = _JumpingSelector()
        super().__init__(selector)
        self._now_s = start_s
        selector.loop = self

    def time(self) -> float:
        """The simulated time, s."""
        return self._now_s

    def call_later(self, delay: float, callback: Callable[[Unpack[_Ts]], object],
                   *args: *_Ts, context: contextvars.Context | None = None
                   ) -> asyncio.TimerHandle:
        """As asyncio's, except that a positive delay is at least the clock's resolution.

        asyncio runs a timer due within its clock resolution (1 ns) at once. On a real clock
        time passes meanwhile; here it would not, and a wait that recomputes what is left of a
        deadline (a few units in the last place) would never see the clock reach it. A delay of
        at least the resolution is one the loop waits for: the clock moves on by it.
        """
        if 0.0 < delay < _RESOLUTION_S:
            delay = _RESOLUTION_S
        return super().call_later(delay, callback, *args, context=context)

    def advance(self, dt_s: float) -> None:
        """Move the clock on by ``dt_s`` (the loop does this itself when it would wait)."""
        if dt_s > 0.0:
            self._now_s += dt_s

    def run_in_executor(self, executor: Executor | None, func: Callable[[Unpack[_Ts]], _T],
                        *args: *_Ts) -> asyncio.Future[_T]:
        """Run ``func`` now, inline: executor work takes no simulated time."""
        future: asyncio.Future[_T] = self.create_future()
        try:
            future.set_result(func(*args))
        except Exception as exc:  # the awaiting coroutine gets it, as from a thread
            future.set_exception(exc)
        return future
