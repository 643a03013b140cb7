"""Lockstep pacing: the simulation advances only on thruster commands, never ahead of them.

Each thruster command the autopilot takes asks for one output period (:meth:`Lockstep.taken`).
The period is simulated once the commands already waiting at the socket have been handled
(the simulator reads every datagram queued at a wake-up, then runs the step), so commands that
arrive together take effect in order and share one period. This is ArduSub's loop: it reads
what came in since the previous loop, then drives its outputs once, with the last command.

A sender faster than the simulator can step (a 200 Hz daemon on a loaded machine) therefore
slows simulation time down instead of queueing commands: the simulator never spends
simulation time on a command the sender has already replaced, and a new command is in force
from the next period on, however busy the machine. Commands that arrive one at a time (an
unloaded machine, or a peer that waits for each period's telemetry) give one period each, so
the same inputs give bit-identical telemetry.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

__all__ = ["Lockstep"]


class Lockstep:
    """Runs ``step`` once per burst of taken commands, after the burst."""

    def __init__(self, step: Callable[[], None]) -> None:
        self._step = step
        self._pending = False

    def taken(self) -> None:
        """A thruster command was applied: one period follows, after the datagrams waiting."""
        if self._pending:
            return
        self._pending = True
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:  # driven without an event loop: nothing can be waiting
            self._run()
            return
        # the socket's reader handles the datagrams queued now (up to its batch) in one
        # callback; a callback scheduled from it runs before the loop reads the socket again
        loop.call_soon(self._run)

    def _run(self) -> None:
        self._pending = False
        self._step()
