"""Flood: 20,000 hostile datagrams/s for 10 s (two sender processes) while the real pilot flies.

The pilot alternates between two stick positions every second; throughout the flood every
output the autopilot receives must be one of the pilot's two commands (never the flood's full
reverse, never neutral from a failsafe), the output rate must hold, the daemon's RSS must not
grow, and the flood must be counted. The figures (offered and processed rates, kernel drops,
RSS) are printed for docs/robustness.md.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from allocator import Vehicle
from tests.support.harness import OutputRecorder, Pilot, rss_kb, udp_drops
from tests.support.procs import REPO_ROOT, MavPeer, expected_allocation

# the daemon's output rate in real time, beside floods: measured with no other test beside it
pytestmark = pytest.mark.alone

FLOOD_RATE_HZ = 20_000.0
FLOOD_S = 10.0
SENDERS = 2
RATE_HZ = 50.0
SENDER = Path(__file__).with_name("flood_sender.py")


def _start_senders(port: int, start_at: float) -> list[subprocess.Popen[str]]:
    return [
        subprocess.Popen(
            [
                sys.executable,
                str(SENDER),
                "--port",
                str(port),
                "--rate",
                str(FLOOD_RATE_HZ / SENDERS),
                "--duration",
                str(FLOOD_S),
                "--start-at",
                str(start_at),
                "--seed",
                str(i),
            ],
            cwd=REPO_ROOT,
            stdout=subprocess.PIPE,
            text=True,
        )
        for i in range(SENDERS)
    ]


@pytest.mark.slow
@pytest.mark.timeout(90)
def test_flood_while_pilot_flies(
    start: Any, autopilot: MavPeer, tmp_path: Path, vehicle: Vehicle
) -> None:
    params = tmp_path / "params.json"
    daemon = start(
        {
            "arming": {"start_armed": True},
            "output": {"rate_hz": RATE_HZ},
            "parameters": {"file": str(params)},
        }
    )
    sticks = (600, 300)
    want = {
        x: tuple(int(p) for p in expected_allocation(vehicle, [x / 10.0, 0, 0, 0, 0, 0]).pwm_us)
        for x in sticks
    }
    port = daemon.gcs_address[1]
    with (
        MavPeer(system=255, component=190, remote=daemon.gcs_address) as pilot_peer,
        OutputRecorder(autopilot) as out,
        Pilot(pilot_peer, rate_hz=25.0, x=sticks[0]) as pilot,
    ):
        daemon.wait_status(lambda s: not s["failsafe"])
        autopilot_sent0 = autopilot.sent
        before = daemon.status()
        drops0 = udp_drops(port)
        start_at = time.monotonic() + 1.0
        senders = _start_senders(port, start_at)
        time.sleep(max(0.0, start_at - time.monotonic()))
        rss: list[int] = []
        switch_s: list[float] = []
        flood_end = start_at + FLOOD_S
        while time.monotonic() < flood_end:
            time.sleep(1.0)
            pilot.x = sticks[(len(switch_s) + 1) % 2]
            switch_s.append(time.monotonic())
            rss.append(rss_kb(daemon.proc.pid))
        reports = [json.loads(p.communicate(timeout=30)[0]) for p in senders]
        time.sleep(1.2)  # one more status write
        after = daemon.status()
        autopilot_sent = autopilot.sent - autopilot_sent0
        drops = udp_drops(port) - drops0
        assert daemon.proc.poll() is None, daemon.log_text()

        flood = out.between(start_at, flood_end)
        rate = len(flood) / FLOOD_S
        gap = out.max_gap_s(start_at, flood_end)
        offered = sum(r["sent"] for r in reports)
        elapsed = max(r["elapsed_s"] for r in reports)
        gcs_after, gcs_before = after["links"]["gcs"], before["links"]["gcs"]
        processed = gcs_after["datagrams"] - gcs_before["datagrams"]
        followed = sum(1 for t, pwm in flood if pwm == want[_stick_at(t, switch_s, sticks)])
        print(
            f"flood: offered {offered} in {elapsed:.1f} s = {offered / elapsed:.0f}/s "
            f"(send errors {sum(r['errors'] for r in reports)}); daemon read {processed} "
            f"= {processed / FLOOD_S:.0f}/s, kernel dropped {drops}; output {rate:.1f} Hz, "
            f"longest gap {gap * 1000:.0f} ms; RSS {rss[0]}..{max(rss)} kB; "
            f"pilot frames sent {pilot.sent}, outputs following the pilot "
            f"{followed}/{len(flood)}"
        )
        # the real pilot stays in charge: every output is one of the pilot's commands
        assert flood and all(pwm in want.values() for _, pwm in flood)
        assert {pwm for _, pwm in flood} == set(want.values())
        assert after["daemon"]["failsafe_events"] == before["daemon"]["failsafe_events"]
        assert after["armed"] is True and not params.exists()
        # the output rate holds (generous bounds for a loaded 2-core machine)
        assert rate > 0.7 * RATE_HZ and gap < 0.5
        # memory does not grow: RSS at the end within 2 MB of RSS one second in
        assert max(rss) - rss[0] < 2048, rss
        # the flood was counted
        assert offered > 0.5 * FLOOD_RATE_HZ * FLOOD_S
        rejected = gcs_after["rejected_sender"] - gcs_before["rejected_sender"]
        assert rejected > 0.5 * processed
        assert gcs_after["bad_frames"] - gcs_before["bad_frames"] > 0.2 * processed
        # nothing of the flood went back out to the ground stations: only the autopilot's own
        # frames (its heartbeat), each to at most every verified GCS peer (max_remotes 32)
        forwarded = gcs_after["forwarded"] - gcs_before["forwarded"]
        assert forwarded <= 32 * autopilot_sent, (forwarded, autopilot_sent)
        assert after["params"]["sets_accepted"] == 0 and after["daemon"]["arm_commands"] == 0


def _stick_at(t: float, switch_s: list[float], sticks: tuple[int, int]) -> int:
    """The stick the pilot was sending at time t (switched at each of `switch_s`)."""
    n = sum(1 for s in switch_s if s <= t)
    return sticks[n % 2]
