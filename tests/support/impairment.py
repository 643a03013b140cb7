"""A link as radios and busy tethers make it: loss, duplication, delay and reordering, fades.

The core, `ImpairedPath`, knows no transport: given when a datagram was sent (s, any clock) it
says when each of its copies is delivered, [] when it is lost. Every copy is delayed on its own
by a uniform draw in [delay_min_s, delay_max_s], so frames overtake each other whenever the
spread exceeds the gap between them (0-60 ms against a 50 Hz stream: up to three frames). A fade
(`Fades`) loses everything sent inside it. Draws come from one seeded `random.Random`, so a run
is repeatable from its seed and the sequence of send times.

`tests.support.impairment_proxy.ImpairmentProxy` puts two paths (one each way) between two UDP
peers on 127.0.0.1; an in-memory transport can drive the same paths on simulated time.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

__all__ = ["CLEAN", "Fades", "ImpairedPath", "Impairment", "PathCounters"]


@dataclass(frozen=True)
class Fades:
    """Periodic fades: from `first_s` on, every `every_s` the link is gone for `length_s`
    (times on the clock the path is driven with)."""

    every_s: float
    length_s: float
    first_s: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.length_s < self.every_s:
            raise ValueError(f"a fade of {self.length_s} s every {self.every_s} s")

    def covers(self, t_s: float) -> bool:
        """Whether the link is faded at `t_s`."""
        if t_s < self.first_s:
            return False
        return (t_s - self.first_s) % self.every_s < self.length_s

    def ends_after(self, t_s: float) -> float:
        """When the fade covering `t_s` ends (`t_s` itself when none does)."""
        if not self.covers(t_s):
            return t_s
        return t_s - (t_s - self.first_s) % self.every_s + self.length_s


@dataclass(frozen=True)
class Impairment:
    """What one direction of the link does to each datagram.

    Attributes:
        loss: probability that a datagram is lost.
        duplicate: probability that a delivered datagram is delivered twice (each copy with
            its own delay).
        delay_min_s, delay_max_s: the uniform range of each copy's delay, s.
        fades: periodic fades, or None.
    """

    loss: float = 0.0
    duplicate: float = 0.0
    delay_min_s: float = 0.0
    delay_max_s: float = 0.0
    fades: Fades | None = None

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if not 0.0 <= self.delay_min_s <= self.delay_max_s:
            raise ValueError(f"delay range [{self.delay_min_s}, {self.delay_max_s}] s")


CLEAN = Impairment()


@dataclass
class PathCounters:
    """What a path did: datagrams offered, lost (drawn or in a fade), copies delivered."""

    offered: int = 0
    lost: int = 0
    faded: int = 0
    duplicated: int = 0
    delivered: int = 0


class ImpairedPath:
    """One direction of an impaired link (see the module docstring)."""

    def __init__(self, impairment: Impairment, seed: int) -> None:
        self.impairment = impairment
        self.counters = PathCounters()
        self._rng = random.Random(seed)

    def deliveries(self, sent_s: float) -> list[float]:
        """When the copies of a datagram sent at `sent_s` arrive, s ([] when it is lost)."""
        imp, c = self.impairment, self.counters
        c.offered += 1
        if imp.fades is not None and imp.fades.covers(sent_s):
            c.faded += 1
            return []
        if self._rng.random() < imp.loss:
            c.lost += 1
            return []
        copies = 1
        if self._rng.random() < imp.duplicate:
            copies = 2
            c.duplicated += 1
        c.delivered += copies
        return [sent_s + self._rng.uniform(imp.delay_min_s, imp.delay_max_s)
                for _ in range(copies)]
