"""The event loop on simulated time: it jumps instead of sleeping, and never livelocks."""

from __future__ import annotations

import asyncio
import contextlib
import time

import pytest

from simulator.virtual_time import VirtualTimeLoop


def _run(coro_fn):  # type: ignore[no-untyped-def]
    loop = VirtualTimeLoop()
    try:
        return loop, loop.run_until_complete(coro_fn(loop))
    finally:
        loop.close()


def test_an_hour_of_sleeps_takes_no_wall_time_and_lands_on_the_deadlines() -> None:
    async def body(loop: VirtualTimeLoop) -> list[float]:
        t0 = loop.time()
        stamps = []
        for _ in range(3600):
            await asyncio.sleep(1.0)
            stamps.append(loop.time() - t0)
        return stamps

    wall0 = time.monotonic()
    _, stamps = _run(body)
    assert time.monotonic() - wall0 < 5.0  # 3600 s of simulated time
    assert stamps[0] == pytest.approx(1.0, abs=1e-9)
    assert stamps[-1] == pytest.approx(3600.0, abs=1e-6)


def test_timers_run_in_order_of_their_deadlines() -> None:
    async def body(loop: VirtualTimeLoop) -> list[tuple[str, float]]:
        order: list[tuple[str, float]] = []
        t0 = loop.time()
        for name, delay in (("c", 0.3), ("a", 0.1), ("b", 0.2)):
            loop.call_later(delay, lambda n=name: order.append((n, loop.time() - t0)))
        await asyncio.sleep(0.5)
        return order

    _, order = _run(body)
    assert [n for n, _ in order] == ["a", "b", "c"]
    assert [t for _, t in order] == pytest.approx([0.1, 0.2, 0.3], abs=1e-9)


def test_a_wait_on_what_is_left_of_a_deadline_ends() -> None:
    # left shrinks to a unit in the last place: a timer that small must still move the clock
    async def body(loop: VirtualTimeLoop) -> int:
        deadline = loop.time() + 0.1
        rounds = 0
        event = asyncio.Event()
        while (left := deadline - loop.time()) > 0.0:
            rounds += 1
            assert rounds < 1000, f"stuck with {left!r} s left"
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(event.wait(), min(left, 0.01))
        return rounds

    _, rounds = _run(body)
    assert 10 <= rounds < 1000


def test_executor_work_runs_inline_and_its_errors_reach_the_caller() -> None:
    async def body(loop: VirtualTimeLoop) -> tuple[int, float]:
        t0 = loop.time()
        value = await asyncio.to_thread(sum, [1, 2, 3])
        with pytest.raises(ZeroDivisionError):
            await loop.run_in_executor(None, lambda: 1 / 0)
        return value, loop.time() - t0

    _, (value, spent) = _run(body)
    assert value == 6 and spent == 0.0
