"""The daemon's output under CPU hogs: busy loops and memory churners on every core.

On the vehicle the companion computer also encodes video. The unit gives the daemon precedence
without real-time privileges (`systemd/rov-thrust-allocator.service`: CPUWeight=1000, Nice=-5;
the BlueOS image: CpuShares 10240). A test cannot raise the daemon's priority without root, so it
shows the mechanism the other way round: the hogs at the daemon's own priority (what the unit
gave before), then at nice +5 (the unit's Nice=-5, seen from the hogs). Every other process of
the test (the pilot, the recorder) keeps nice 0 in both runs.

Asserted with the hogs niced: output rate within 5 % of the pilot's 50 Hz and no gap longer
than half the autopilot script's expiry (RVA_HOLD_MS 200 ms). Both runs are printed
(`pytest -s`) for docs/robustness.md; the machine is shared, so the equal-priority run is a
figure, not an assertion.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import pytest

from tests.support.harness import OutputRecorder, Pilot
from tests.support.procs import MavPeer

# the daemon's output rate in real time, beside floods: measured with no other test beside it
pytestmark = pytest.mark.alone

RATE_HZ = 50.0
HOLD_MS = 200.0  # the script's RVA_HOLD_MS (tests.support.fake_autopilot.SCRIPT_SETUP)
MEASURE_S = 8.0
UNIT_NICE = 5  # the unit's Nice=-5, seen from the hogs

_BUSY = "while True: pass"
_CHURN = ("block = bytearray(64 << 20)\nwhile True:\n"
          "    for i in range(0, len(block), 4096): block[i] = (block[i] + 1) & 255\n"
          "    block = bytearray(64 << 20)\n")


@contextmanager
def hogs(nice: int) -> Iterator[list[int]]:
    """A busy loop and a memory churner per core, at `nice` (same session: one autogroup)."""
    procs: list[subprocess.Popen[bytes]] = []
    try:
        for _ in range(os.cpu_count() or 1):
            for code in (_BUSY, _CHURN):
                argv = ["nice", "-n", str(nice), sys.executable, "-c", code]
                procs.append(subprocess.Popen(argv))
        time.sleep(0.5)  # every hog running
        yield [p.pid for p in procs]
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait(5)


def _run_delay_s(pid: int) -> float:
    """Time the process's threads spent runnable but waiting for a CPU, s (schedstat)."""
    with open(f"/proc/{pid}/schedstat", encoding="ascii") as f:
        return int(f.read().split()[1]) / 1e9


def _fly(out: OutputRecorder, gcs: MavPeer, pid: int) -> tuple[float, float, float]:
    """Output rate (Hz), longest gap (ms), the daemon's wait for a CPU (ms per s)."""
    with Pilot(gcs, rate_hz=RATE_HZ, x=300):
        time.sleep(0.5)
        t0, wait0 = time.monotonic(), _run_delay_s(pid)
        time.sleep(MEASURE_S)
        t1, wait1 = time.monotonic(), _run_delay_s(pid)
    return out.rate_hz(t0, t1), 1e3 * out.max_gap_s(t0, t1), 1e3 * (wait1 - wait0) / (t1 - t0)


def test_output_rate_and_gaps_under_cpu_hogs(start: Any, autopilot: MavPeer) -> None:
    daemon = start({"arming": {"start_armed": True}, "output": {"rate_hz": RATE_HZ}})
    figures: dict[str, tuple[float, float, float]] = {}
    with (
        MavPeer(system=255, component=190, remote=daemon.gcs_address) as gcs,
        OutputRecorder(autopilot) as out,
    ):
        figures["no hogs"] = _fly(out, gcs, daemon.proc.pid)
        for name, nice in (("hogs at the daemon's priority", 0),
                           (f"hogs at nice +{UNIT_NICE}", UNIT_NICE)):
            with hogs(nice) as pids:
                figures[name] = _fly(out, gcs, daemon.proc.pid)
                assert all(os.path.exists(f"/proc/{pid}") for pid in pids)
    status = daemon.status()
    print("\n" + "; ".join(f"{name}: {hz:.1f} Hz, longest gap {gap:.1f} ms, daemon waited "
                           f"{wait:.0f} ms/s for a CPU"
                           for name, (hz, gap, wait) in figures.items())
          + f" ({2 * (os.cpu_count() or 1)} hogs on {os.cpu_count()} cores; failsafe events "
            f"{status['daemon']['failsafe_events']})")
    hz, gap_ms, _ = figures[f"hogs at nice +{UNIT_NICE}"]
    assert abs(hz - RATE_HZ) <= 0.05 * RATE_HZ
    assert gap_ms <= HOLD_MS / 2
