"""The pilot's link as radios and busy tethers make it, between a real ground station and the
real daemon: loss, duplicates, reordering, fades, a ground station that stops.

A pymavlink ground station (255/190) flies through `ImpairmentProxy` (real UDP on 127.0.0.1,
both directions impaired) to the daemon's ground-station port; the daemon drives a
`FakeArduSub` that answers its preflight, and every thruster command it receives is recorded.
Each frame's forward stick is one of 17 levels (`link_flight`), so every command says which
frame it came from. The figures are printed (`pytest -s`) for docs/robustness.md.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest

from tests.robustness.link_flight import LevelPilot, calibrate, read_flight
from tests.support.harness import NEUTRAL_PWM, OutputRecorder
from tests.support.impairment import CLEAN, Fades, Impairment
from tests.support.impairment_proxy import ImpairmentProxy
from tests.support.procs import DaemonProcess, MavPeer

TIMEOUT_S = 1.0  # BASE_CONFIG's failsafe.timeout_s
ROUGH = Impairment(loss=0.2, duplicate=0.1, delay_min_s=0.0, delay_max_s=0.06)
FLIGHT_S = 12.0


class Rig:
    """Daemon, proxy, ground station, output recorder and the level table, ready to fly."""

    def __init__(self, daemon: DaemonProcess, proxy: ImpairmentProxy, gcs: MavPeer,
                 out: OutputRecorder) -> None:
        self.daemon, self.proxy, self.gcs, self.out = daemon, proxy, gcs, out
        self.table = calibrate(gcs, out)


@pytest.fixture
def rig(start: Any, autopilot: MavPeer) -> Iterator[Rig]:
    daemon = start({"arming": {"start_armed": True}, "output": {"rate_hz": 50.0}})
    with (
        ImpairmentProxy(daemon.gcs_address, up=CLEAN, down=CLEAN, seed=21) as proxy,
        MavPeer(system=255, component=190, remote=proxy.address) as gcs,
        OutputRecorder(autopilot) as out,
    ):
        yield Rig(daemon, proxy, gcs, out)


def _order_counters(daemon: DaemonProcess, after_s: float) -> dict[str, Any]:
    return daemon.wait_status(lambda s: s["time_unix"] > after_s + 1.2, timeout_s=5.0)


def test_loss_duplicates_and_reordering_never_apply_an_older_frame(rig: Rig) -> None:
    rig.proxy.set_up(ROUGH)
    rig.proxy.down.impairment = ROUGH
    before = rig.daemon.status()["pilot_order"]
    with LevelPilot(rig.gcs) as pilot:
        t0 = time.monotonic()
        time.sleep(FLIGHT_S)
        t1 = time.monotonic()
    flight = read_flight(rig.out, rig.table, pilot.sent_s, t0 + 0.1, t1)
    status = _order_counters(rig.daemon, time.time())
    order = {k: status["pilot_order"][k] - before[k] for k in before}
    up = rig.proxy.up.counters
    print(f"\nlink 20 % loss, 10 % dup, 0-60 ms: pilot sent {len(pilot.sent_s)} frames, "
          f"proxy lost {up.lost}, duplicated {up.duplicated}; {len(flight.commands)} commands, "
          f"{flight.older_after_newer} older after newer; dropped older {order['older']}, "
          f"duplicate {order['duplicate']}; first-output latency p50 "
          f"{flight.percentile_ms(50):.1f} ms, p99 {flight.percentile_ms(99):.1f} ms, max "
          f"{flight.percentile_ms(100):.1f} ms; neutral outputs {len(flight.neutral_s)}, "
          f"unknown {flight.unknown}")
    assert len(flight.commands) > 0.5 * FLIGHT_S * 50 * 0.8
    assert flight.older_after_newer == 0
    assert order["older"] > 0 and order["duplicate"] > 0
    assert flight.percentile_ms(99) <= 100.0
    assert not flight.neutral_s, "a blink to neutral under loss alone"
    assert flight.unknown == 0


def test_fades_shorter_than_the_timeout_hold_the_command(rig: Rig) -> None:
    fade_s, every_s = 0.3, 2.0
    first_s = time.monotonic() + 0.5
    fades = Fades(every_s=every_s, length_s=fade_s, first_s=first_s)
    rig.proxy.set_up(Impairment(fades=fades))
    rig.proxy.down.impairment = Impairment(fades=fades)
    failsafes = rig.daemon.status()["daemon"]["failsafe_events"]
    with LevelPilot(rig.gcs) as pilot:
        t0 = time.monotonic()
        time.sleep(4 * every_s)
        t1 = time.monotonic()
    flight = read_flight(rig.out, rig.table, pilot.sent_s, t0 + 0.1, t1)
    backs_ms: list[float] = []
    ends_ms: list[float] = []
    held_gaps_ms: list[float] = []
    for n in range(4):
        start, end = first_s + n * every_s, first_s + n * every_s + fade_s
        during = rig.out.between(start, end)
        held_gaps_ms.append(1e3 * rig.out.max_gap_s(start, end))
        assert during and all(p != NEUTRAL_PWM for _, p in during), f"fade {n}: not held"
        back = [(t, i) for t, i in flight.commands if pilot.sent_s[i] >= end]
        assert back, f"fade {n}: the sticks never came back"
        # from the first frame through after the fade (the pilot's 50 Hz phase is not the
        # daemon's) and from the fade's end
        first = next(i for i, s in enumerate(pilot.sent_s) if s >= end)
        backs_ms.append(1e3 * (back[0][0] - pilot.sent_s[first]))
        ends_ms.append(1e3 * (back[0][0] - end))
    status = rig.daemon.status()
    print(f"\nfades {fade_s * 1e3:.0f} ms every {every_s:.0f} s: held (outputs during each fade, "
          f"longest gap {max(held_gaps_ms):.1f} ms); sticks back "
          f"{', '.join(f'{b:.1f}' for b in backs_ms)} ms after the first frame through "
          f"({', '.join(f'{b:.1f}' for b in ends_ms)} ms after the fade's end); failsafe "
          f"events {status['daemon']['failsafe_events'] - failsafes}")
    assert max(backs_ms) <= 100.0
    assert not flight.neutral_s
    assert status["daemon"]["failsafe_events"] == failsafes


def test_a_ground_station_that_stops_ends_in_neutral_and_nothing_revives(rig: Rig) -> None:
    rig.proxy.set_up(ROUGH)
    rig.proxy.down.impairment = ROUGH
    with LevelPilot(rig.gcs) as pilot:
        time.sleep(2.0)
    last_sent = pilot.stop()
    time.sleep(TIMEOUT_S + 1.5)
    after = rig.out.between(last_sent, time.monotonic())
    neutral_at = next((t for t, p in after if p == NEUTRAL_PWM), None)
    assert neutral_at is not None, "never neutral after the ground station stopped"
    revived = [p for t, p in after if t > neutral_at and p != NEUTRAL_PWM]
    print(f"\nstop under 20 % loss, 10 % dup, 0-60 ms: neutral "
          f"{neutral_at - last_sent:.3f} s after the last frame sent (timeout {TIMEOUT_S} s); "
          f"{len(revived)} outputs with thrust after it")
    assert neutral_at - last_sent <= TIMEOUT_S + 0.2
    assert not revived
