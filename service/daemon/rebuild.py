"""New allocators off the hot path: after an allocation parameter change or a battery voltage move.

`rebuild_loop` wakes on `ThrustControl`'s rebuild event (a parameter of `Effect.ALLOCATOR`, a
``BATT_*`` change, the battery follower's `wake`) and at least every `CHECK_PERIOD_S` (so that
telemetry going stale is noticed without a sample). The spec to build is the parameters'
(`allocator_spec`) with the supply voltage the follower selects (`BatteryFollower.select`); an
equal spec builds nothing. The build runs in a worker thread (`build_allocator`) and the result
is swapped in between two hot-path calls (`ThrustControl.install_allocator`). A build that fails
keeps the previous allocator and puts the previous parameter values back into the registry
(`ThrustControl.restore_params`; the voltage in use stays).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
from collections.abc import Callable
from typing import TYPE_CHECKING

from allocator import AllocatorError
from service.params.table import allocator_spec, build_allocator, spec_values

if TYPE_CHECKING:
    from service.daemon.control import ThrustControl

__all__ = ["CHECK_PERIOD_S", "rebuild_loop"]

_log = logging.getLogger(__name__)
#: The longest the loop sleeps without a rebuild request: the staleness check's period.
CHECK_PERIOD_S = 0.5


async def rebuild_loop(control: ThrustControl, say_error: Callable[[str], None]) -> None:
    """Rebuild ``control``'s Allocator whenever its spec changes; runs forever."""
    battery = control.battery
    while True:
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(CHECK_PERIOD_S):
                await control.rebuild_event.wait()
        control.rebuild_event.clear()
        params = allocator_spec(control.registry.snapshot(), control.vehicle.n_thrusters)
        voltage_v, source = battery.select(params.supply_voltage_v, control.clock())
        spec = dataclasses.replace(params, supply_voltage_v=voltage_v)
        if spec == control.spec:
            control.set_param_spec(params)
            battery.commit(voltage_v, source)
            continue
        try:
            new = await asyncio.to_thread(build_allocator, control.vehicle, spec)
        except (AllocatorError, ValueError) as exc:
            control.counters.rebuild_failures += 1
            _log.error("allocator rebuild failed, previous settings kept: %s", exc)
            say_error(f"Allocation change refused: {exc}")
            control.restore_params(spec_values(control.param_spec))
            continue
        control.install_allocator(new, spec, params)
        battery.commit(voltage_v, source)
        _log.info("allocator rebuilt: %s", spec)
