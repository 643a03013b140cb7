"""Dive log: every armed period recorded as one compact CSV and a MAVLink telemetry log.

Each dive is ``dives/dive-<UTC start>.csv`` in the status file's folder (no status file: no
log), with ``dive-<UTC start>.tlog`` beside it (`service.daemon.dive_tlog`: the same samples
as MAVLink frames, for MAVExplorer or UAV Log Viewer). While armed, a row is taken at
`SAMPLE_HZ` from the command in force and the assists' estimate: time, mode, sticks, the
demanded, feasible and achieved wrenches, the scales, every thruster's thrust and PWM, depth,
heading, the supply voltage. Rows are kept in memory and appended to the files by a worker
thread once a second and at disarm: the thrust path never waits for the disk. Disk use is
bounded: after each dive the oldest dives go first until at most `MAX_DIVES` dives and
`MAX_TOTAL_BYTES` remain, and a dive stops growing at `MAX_DIVE_BYTES` in either file (the
rest of it is not recorded, and the CSV's last row says so).
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from pathlib import Path
from typing import Any

from allocator import DOF_NAMES
from service.daemon.dive_tlog import TlogEncoder
from service.daemon.live_view import daemon_live_message

__all__ = ["MAX_DIVES", "MAX_TOTAL_BYTES", "SAMPLE_HZ", "DiveRecorder", "dive_files",
           "dive_loop"]

SAMPLE_HZ = 10.0
MAX_DIVES = 50
MAX_TOTAL_BYTES = 256 * 1024 * 1024
MAX_DIVE_BYTES = 64 * 1024 * 1024  # about 3 h of tlog (615 B a sample), 10 h of CSV
_FLUSH_S = 1.0
_log = logging.getLogger(__name__)


def dive_files(folder: Path) -> list[Path]:
    """The dive files in ``folder``, oldest first (names sort by their UTC start)."""
    try:
        return sorted(p for p in folder.glob("dive-*.csv") if p.is_file())
    except OSError:
        return []


def _header(n: int, n_sub: int) -> str:
    cols = ["t_s", "mode", "stick_forward", "stick_lateral", "stick_throttle", "stick_yaw",
            *(f"{k}_{d}" for k in ("tau_d", "tau_f", "tau_a") for d in DOF_NAMES),
            "scale", *(f"scale_{k + 1}" for k in range(n_sub)),
            *(f"thrust_{i + 1}_n" for i in range(n)), *(f"pwm_{i + 1}_us" for i in range(n)),
            "depth_m", "heading_deg", "supply_v"]
    return ",".join(cols) + "\n"


def _num(value: float | None, digits: int = 3) -> str:
    if value is None or not math.isfinite(value):
        return ""
    return f"{value:.{digits}f}".rstrip("0").rstrip(".") or "0"


class DiveRecorder:
    """Rows in memory, files on disk; `sample` on the loop, `flush` in a worker thread."""

    def __init__(self, folder: Path, n_thrusters: int, n_subsystems: int) -> None:
        self.folder = folder
        self.header = _header(n_thrusters, n_subsystems)
        self.path: Path | None = None
        self.rows: list[str] = []
        self.bytes = 0
        self.tlog: list[bytes] = []
        self.tlog_bytes = 0
        self.start_s = 0.0
        self.full = False
        self.dives = 0
        self.write_errors = 0

    def begin(self, now_s: float) -> None:
        """A dive starts (armed)."""
        stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
        self.path = self.folder / f"dive-{stamp}.csv"
        self.rows = [self.header]
        self.bytes = len(self.header)
        self.tlog = []
        self.tlog_bytes = 0
        self.start_s = now_s
        self.full = False
        self.dives += 1

    def sample(self, now_s: float, mode: int, sticks: tuple[float, ...], command: Any,
               depth_m: float | None, heading_rad: float | None, supply_v: float) -> None:
        """One row of the dive in progress."""
        if self.path is None or self.full:
            return
        values = [_num(now_s - self.start_s, 2), str(mode), *(_num(s) for s in sticks[:4]),
                  *(_num(v, 2) for v in command.tau_demanded.tolist()),
                  *(_num(v, 2) for v in command.tau_feasible.tolist()),
                  *(_num(v, 2) for v in command.tau_achieved.tolist()),
                  _num(float(command.scale)), *(_num(s) for s in command.subsystem_scales),
                  *(_num(f, 2) for f in command.thrust_n.tolist()),
                  *(str(p) for p in command.pwm_list()),
                  _num(depth_m), _num(None if heading_rad is None else
                                      math.degrees(heading_rad) % 360.0, 1), _num(supply_v, 2)]
        row = ",".join(values) + "\n"
        if self.bytes + len(row) > MAX_DIVE_BYTES:
            self.full = True
            row = "# dive over the size bound: not recorded from here\n"
        self.rows.append(row)
        self.bytes += len(row)

    def sample_tlog(self, records: bytes) -> None:
        """The same sample's telemetry-log records (`TlogEncoder.sample`)."""
        if self.path is None or self.full or self.tlog_bytes + len(records) > MAX_DIVE_BYTES:
            return
        self.tlog.append(records)
        self.tlog_bytes += len(records)

    def take(self) -> tuple[Path | None, list[str], bytes]:
        """The rows and records not yet written and their CSV file (for `write`)."""
        rows, self.rows = self.rows, []
        records, self.tlog = b"".join(self.tlog), []
        return self.path, rows, records

    def end(self) -> None:
        """The dive is over (disarmed)."""
        self.path = None

    def write(self, path: Path, rows: list[str], records: bytes = b"") -> None:
        """Append rows to a dive's CSV and records to its tlog (worker thread)."""
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            with path.open("a", encoding="utf-8") as out:
                out.write("".join(rows))
            if records:
                with path.with_suffix(".tlog").open("ab") as log:
                    log.write(records)
        except OSError as exc:
            self.write_errors += 1
            _log.warning("dive log: cannot write %s: %s", path, exc)

    def prune(self) -> None:
        """Oldest dives out until the bounds hold (worker thread)."""
        files = dive_files(self.folder)
        sizes = {p: p.stat().st_size + _size(p.with_suffix(".tlog")) for p in files}
        total = sum(sizes.values())
        while files and (len(files) > MAX_DIVES or total > MAX_TOTAL_BYTES):
            oldest = files.pop(0)
            total -= sizes[oldest]
            try:
                oldest.unlink()
                oldest.with_suffix(".tlog").unlink(missing_ok=True)
            except OSError as exc:
                _log.warning("dive log: cannot remove %s: %s", oldest, exc)


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


async def dive_loop(daemon: Any) -> None:
    """Record each armed period of a running `service.daemon.Daemon` (needs a status file)."""
    status_file = daemon.config.telemetry.status_file
    if status_file is None:
        return
    recorder = DiveRecorder(Path(status_file).parent / "dives", daemon.vehicle.n_thrusters,
                            len(daemon.vehicle.subsystems))
    tlog = TlogEncoder(daemon.system_id, daemon.component_id,
                       [t.channel for t in daemon.vehicle.thrusters])
    try:
        await _record(daemon, recorder, tlog, 1.0 / SAMPLE_HZ)
    finally:
        path, rows, records = recorder.take()  # the daemon is stopping: the dive's last second
        if path is not None and rows:
            recorder.write(path, rows, records)


async def _record(daemon: Any, recorder: DiveRecorder, tlog: TlogEncoder,
                  period_s: float) -> None:
    control = daemon.control
    clock = daemon.clock
    next_flush_s = clock() + _FLUSH_S
    while True:
        await asyncio.sleep(period_s)
        now_s = clock()
        armed = control.arming.armed and not control.stopped
        if armed and recorder.path is None:
            recorder.begin(now_s)
        if recorder.path is None:
            continue
        path = recorder.path
        if armed:
            assists = control.assists
            snap = assists.estimate.snapshot(now_s)
            s = assists.sticks
            sticks = (s.forward, s.lateral, s.throttle, s.yaw)
            heading = None if snap.attitude is None else snap.attitude.yaw_rad
            recorder.sample(now_s, int(assists.mode), sticks, control.command, snap.depth_m,
                            heading, control.battery.in_use_v)
            recorder.sample_tlog(tlog.sample(
                now_s, command=control.command, live=daemon_live_message(daemon, now_s),
                mode=int(assists.mode), armed=True, sticks=sticks, depth_m=snap.depth_m,
                heading_rad=heading, supply_v=control.battery.in_use_v))
        else:
            recorder.end()
        if not armed or now_s >= next_flush_s:
            next_flush_s = now_s + _FLUSH_S
            _, rows, records = recorder.take()
            if rows:
                await asyncio.to_thread(recorder.write, path, rows, records)
            if not armed:
                await asyncio.to_thread(recorder.prune)
