"""What `rovalloc demo` shows: a live terminal table, one line per phase, and the PNG plot.

Plain ASCII and two ANSI sequences (cursor home, clear to end of screen), so any terminal that
claims to be a TTY shows the table; with stdout not a TTY (or TERM=dumb) the demo prints one
line per phase instead. The plot uses matplotlib's Agg backend, imported only when drawn.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from allocator import DOF_NAMES, Allocation, Vehicle
from demo.station import Sample, VehicleView

__all__ = ["ANSI_HOME_CLEAR", "Frame", "direction_error_deg", "phase_line", "render_table",
           "thruster_labels", "write_plot"]

ANSI_HOME_CLEAR = "\x1b[H\x1b[J"
_UNITS = ("N", "N", "N", "Nm", "Nm", "Nm")


@dataclass(frozen=True)
class Frame:
    """Everything one redraw needs besides the vehicle view."""

    title: str
    links: str
    phase_index: int
    phase_count: int
    phase_name: str
    script_time_s: float
    script_total_s: float
    sticks: tuple[int, int, int, int]  # x, y, z, r as sent
    demanded: Allocation  # computed in the demo from the sticks (same mapping and allocator)
    controlled_dofs: tuple[int, ...]
    # a pilot assist (STABILIZE, DEPTH HOLD) adds its corrections to the pilot's demand before
    # allocation, so the achieved wrench is not meant to point along the sticks' demand
    assisted: bool = False


def thruster_labels(vehicle: Vehicle) -> list[str]:
    """'1 FR', '2 FL', ... from the thruster names' initials."""
    labels = []
    for i, t in enumerate(vehicle.thrusters):
        initials = "".join(part[:1] for part in t.name.split("_") if part).upper()
        labels.append(f"{i + 1} {initials[:3]}")
    return labels


def direction_error_deg(achieved: Sequence[float] | np.ndarray,
                        demanded: Sequence[float] | np.ndarray,
                        dofs: Sequence[int]) -> float | None:
    """Angle (degrees) between two wrenches over the controlled DOFs; None for a zero demand."""
    a = np.asarray(achieved, dtype=float)[list(dofs)]
    d = np.asarray(demanded, dtype=float)[list(dofs)]
    na, nd = float(np.linalg.norm(a)), float(np.linalg.norm(d))
    if nd < 1e-9 or na < 1e-9:
        return None
    cos = float(np.clip(a @ d / (na * nd), -1.0, 1.0))
    return math.degrees(math.acos(cos))


def _row(label: str, values: Sequence[float] | np.ndarray | None, fmt: str = "{:+8.1f}",
         width: int = 16) -> str:
    if values is None:
        return f"{label:<{width}}" + "       -" * 6
    # round first so that -0.004 shows as +0.0, not -0.0
    return f"{label:<{width}}" + "".join(fmt.format(round(v, 1) + 0.0) for v in values)


def render_table(frame: Frame, view: VehicleView, labels: Sequence[str],
                 channels: Sequence[int]) -> str:
    """The live table as text (no ANSI codes; the caller positions the cursor)."""
    x, y, z, r = frame.sticks
    d = frame.demanded
    lines = [
        f"{frame.title}",
        f"{frame.links}",
        f"phase {frame.phase_index + 1}/{frame.phase_count}: {frame.phase_name:<34}"
        f"script {frame.script_time_s:5.1f}/{frame.script_total_s:.0f} s   "
        f"sim t {view.sim_time_s:6.2f} s",
        f"sticks (MANUAL_CONTROL)  x {x:+5d}  y {y:+5d}  z {z:4d}  r {r:+5d}",
        "",
        f"{'wrench':<16}" + "".join(f"{n + ' ' + u:>8}" for n, u in zip(DOF_NAMES, _UNITS,
                                                                        strict=True)),
        _row("demanded *", d.tau_demanded),
        _row("feasible *", d.tau_feasible),
        _row("achieved (sim)", view.tau_b),
    ]
    err = direction_error_deg(view.tau_b, d.tau_demanded, frame.controlled_dofs) \
        if view.tau_b is not None and not frame.assisted else None
    scale = "-" if view.scale is None else f"{view.scale:.3f}"
    sat = "-" if view.saturated is None else str(view.saturated)
    lines += [
        f"scale {scale} (daemon ALLOC_SCL)   saturated {sat} (SAT_CNT)   "
        f"direction error {'-' if err is None else f'{err:.2f} deg'}"
        f"{'   (assist on: achieved = demand + hold corrections)' if frame.assisted else ''}",
        "* computed here from the sticks sent, with the daemon's pilot mapping, allocator",
        "  and config; 'achieved' is the wrench the simulator applies (DEBUG_FLOAT_ARRAY TAU_B)",
        "",
        f"{'thruster':<16}" + "".join(f"{lab:>8}" for lab in labels),
        _row("thrust cmd N", view.command_thrust_n) + "  daemon",
        _row("thrust sim N", view.sim_thrust_n) + "  simulator",
    ]
    pwm = None if view.servo_pwm_us is None else [view.servo_pwm_us[c - 1] for c in channels]
    lines.append(_row("PWM us", pwm, "{:8.0f}") + "  simulator")
    roll, pitch, _ = view.attitude_rad or (0.0, 0.0, 0.0)
    roll_deg, pitch_deg = round(math.degrees(roll)), round(math.degrees(pitch))  # no "-0"
    heading = round(view.heading_deg, 1) % 360.0  # 359.97 shows as 0.0, not 360.0
    n, e, dep = view.position_ned_m or (0.0, 0.0, 0.0)
    lines += [
        "",
        f"vehicle  speed {view.speed_m_s:4.2f} m/s   heading {heading:5.1f} deg   "
        f"depth {dep:5.2f} m",
        f"         roll {roll_deg:+4d} deg   pitch {pitch_deg:+4d} deg   "
        f"position N {n:+6.2f} m  E {e:+6.2f} m",
        "Ctrl-C stops: the daemon commands neutral thrust, then everything exits.",
    ]
    return "\n".join(lines) + "\n"


def phase_line(frame: Frame, view: VehicleView) -> str:
    """One line summarising the end of a phase (for output that is not a terminal)."""
    x, y, z, r = frame.sticks
    d = frame.demanded
    tau = view.tau_b or (0.0,) * 6
    err = None if frame.assisted else direction_error_deg(tau, d.tau_demanded,
                                                          frame.controlled_dofs)
    dofs = frame.controlled_dofs
    dem = " ".join(f"{DOF_NAMES[i]}{d.tau_demanded[i]:+.1f}" for i in dofs)
    ach = " ".join(f"{DOF_NAMES[i]}{tau[i]:+.1f}" for i in dofs)
    scale = "-" if view.scale is None else f"{view.scale:.2f}"
    return (f"[{frame.script_time_s:5.1f} s] {frame.phase_name}: sticks x={x:+d} y={y:+d} "
            f"z={z} r={r:+d} | demanded {dem} | achieved {ach}"
            f"{' (+ assist)' if frame.assisted else ''} | scale {scale}"
            f"{'' if err is None else f' dir.err {err:.2f} deg'} | speed {view.speed_m_s:.2f} "
            f"m/s heading {round(view.heading_deg) % 360:03d} depth "
            f"{(view.position_ned_m or (0, 0, 0))[2]:.2f} m")


def write_plot(samples: Sequence[Sample], phase_names: Sequence[str], labels: Sequence[str],
               path: Path, title: str) -> Path:
    """Trajectory, thrust per thruster, scale, speed and depth over time, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, 2, figsize=(13, 8.5))
    ax_traj, ax_thrust, ax_speed, ax_scale = axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]
    if samples:
        t = np.array([s.sim_time_s for s in samples])
        north = np.array([s.north_m for s in samples])
        east = np.array([s.east_m for s in samples])
        thrust = np.array([s.thrust_n for s in samples])
        phases = np.array([s.phase for s in samples])
        for k, name in enumerate(phase_names):
            mask = phases == k
            if mask.any():
                ax_traj.plot(east[mask], north[mask], label=name)
        ax_traj.plot(east[0], north[0], "ko", label="start")
        for j, label in enumerate(labels):
            ax_thrust.plot(t, thrust[:, j], label=label)
        ax_speed.plot(t, [s.speed_m_s for s in samples], label="speed (m/s)")
        ax_speed.plot(t, [s.depth_m for s in samples], label="depth (m)")
        target = [np.nan if s.depth_target_m is None else s.depth_target_m for s in samples]
        if not np.all(np.isnan(target)):
            ax_speed.plot(t, target, "k--", lw=0.9, label="DEPTH HOLD target (m)")
        ax_scale.plot(t, [s.scale for s in samples], color="tab:red")
        starts = [(float(t[np.argmax(phases == k)]), name) for k, name in enumerate(phase_names)
                  if (phases == k).any()]
        for ax in (ax_thrust, ax_speed, ax_scale):
            for start, _ in starts[1:]:
                ax.axvline(start, color="0.8", lw=0.8)
        for start, name in starts:
            ax_scale.text(start, 1.04, name, fontsize=7, rotation=25, va="bottom")
    ax_traj.set(title="trajectory (top view)", xlabel="east (m)", ylabel="north (m)")
    ax_traj.axis("equal")
    ax_traj.legend(fontsize=7)
    ax_thrust.set(title="thrust per thruster (simulator)", xlabel="sim time (s)",
                  ylabel="thrust (N)")
    ax_thrust.legend(fontsize=7, ncol=3)
    ax_speed.set(title="speed and depth", xlabel="sim time (s)")
    ax_speed.legend(fontsize=7)
    ax_scale.set(title="stage-1 scale (daemon ALLOC_SCL)", xlabel="sim time (s)",
                 ylabel="scale", ylim=(0.0, 1.25))
    for ax in axes.flat:
        ax.grid(True, lw=0.4)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
