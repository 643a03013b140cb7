"""Ground-station side of the end-to-end tests: fly sticks, rebuild the vehicle state, physics.

A uniquely named module (not conftest) so that imports cannot pick up another directory's
helpers. Everything expected is computed from the shipped configs through public APIs.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from allocator import Vehicle
from demo.stack import LoopbackStack
from service.config.daemon_config import load_service_config
from service.pilot.mapping import PilotMapper
from simulator import SimConfig, SixDofModel
from simulator.dynamics import rotation_matrix
from tests.support.procs import MavPeer

ARM_DISARM = 400  # MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = 176  # MAV_CMD_DO_SET_MODE
DAEMON_COMPONENT = 191
STABILIZE, DEPTH_HOLD, MANUAL = 0, 2, 19  # the daemon's assist modes (ArduSub's numbers)
NEUTRAL = (0, 0, 500, 0)  # sticks centred


@dataclass(frozen=True)
class State:
    """One simulator output period as the ground station sees it (simulation time)."""

    t_s: float
    eta: np.ndarray  # x y z (NED, m), roll pitch yaw (rad)
    nu: np.ndarray  # u v w (body, m/s), p q r (rad/s)
    tau_b: np.ndarray  # applied wrench X Y Z K M N
    thrust_n: np.ndarray  # per thruster


@dataclass
class Flight:
    """What came back while flying: states plus the latest of a few other messages."""

    states: list[State] = field(default_factory=list)
    named: dict[str, float] = field(default_factory=dict)  # NAMED_VALUE_FLOAT by name
    heartbeats: dict[tuple[int, int], Any] = field(default_factory=dict)
    other: list[Any] = field(default_factory=list)

    def window(self, last_s: float) -> list[State]:
        """The states of the last `last_s` seconds of simulation time."""
        end = self.states[-1].t_s
        return [s for s in self.states if s.t_s >= end - last_s]


class Tracker:
    """Pairs each TAU_B with the ATTITUDE and LOCAL_POSITION_NED of the same output period."""

    def __init__(self, n_thrusters: int) -> None:
        self.n = n_thrusters
        self.attitude: Any = None
        self.position: Any = None

    def feed(self, msg: Any, flight: Flight) -> None:
        kind = msg.get_type()
        if kind == "ATTITUDE":
            self.attitude = msg
        elif kind == "LOCAL_POSITION_NED":
            self.position = msg
        elif kind == "DEBUG_FLOAT_ARRAY" and _text(msg.name) == "TAU_B":
            if self.attitude is None or self.position is None:
                return
            a, p = self.attitude, self.position
            r_nb = rotation_matrix(a.roll, a.pitch, a.yaw)
            nu1 = r_nb.T @ np.array([p.vx, p.vy, p.vz])
            data = np.array(msg.data, dtype=float)
            flight.states.append(State(
                msg.time_usec * 1e-6, np.array([p.x, p.y, p.z, a.roll, a.pitch, a.yaw]),
                np.r_[nu1, a.rollspeed, a.pitchspeed, a.yawspeed], data[:6],
                data[6:6 + self.n]))
        elif kind == "NAMED_VALUE_FLOAT":
            flight.named[_text(msg.name)] = float(msg.value)
        elif kind == "HEARTBEAT":
            flight.heartbeats[(msg.get_srcSystem(), msg.get_srcComponent())] = msg
        else:
            flight.other.append(msg)


def _text(raw: object) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).rstrip("\x00")


def drain(peer: MavPeer) -> int:
    """Discard every datagram already queued (a lockstep stream piles up between flights)."""
    return peer.discard_queued()


def fly(gcs: MavPeer, n_thrusters: int, sticks: tuple[int, int, int, int], sim_s: float,
        timeout_s: float = 30.0) -> Flight:
    """Hold the sticks (x, y, z, r) at 20 Hz until `sim_s` of simulation time flew under them
    (within `timeout_s` on the peer's clock: wall clock, or a `SimStack`'s simulated time).

    Each stick message is followed by a TIMESYNC request (until one is answered). It takes the
    sticks' way: the daemon handles the sticks, then passes the request on to the autopilot,
    which answers with its simulation time. Every command the autopilot receives after the
    request is the daemon's for these sticks (each frame the daemon sends after handling them
    carries them), so the flight's states are those after that time, less the output period
    then under way: none carries an earlier command, however far the simulation ran before the
    sticks reached it (a lockstep simulation runs many times faster than real time).
    """
    drain(gcs)
    flight = Flight()
    tracker = Tracker(n_thrusters)
    x, y, z, r = sticks
    probe_ts1 = time.monotonic_ns()
    after_us: int | None = None  # the autopilot's time when the sticks had reached it
    first: int | None = None  # index of the flight's first state
    deadline = gcs.now() + timeout_s
    next_send = gcs.now()
    while gcs.now() < deadline:
        now = gcs.now()
        if now >= next_send:
            gcs.send(gcs.mav.manual_control_encode(1, x, y, z, r, 0))
            if after_us is None:
                gcs.send(gcs.mav.timesync_encode(0, probe_ts1))
            next_send = now + 0.05
        for msg in gcs.read_datagram(max(0.001, next_send - gcs.now())):
            if msg.get_type() == "TIMESYNC" and msg.tc1 != 0 and msg.ts1 == probe_ts1:
                after_us = msg.tc1 // 1000 if after_us is None else after_us
            else:
                tracker.feed(msg, flight)
        if first is None and after_us is not None:
            later = [i for i, s in enumerate(flight.states) if round(s.t_s * 1e6) > after_us]
            first = later[1] if len(later) > 1 else None
        if first is not None and flight.states[-1].t_s - flight.states[first].t_s >= sim_s:
            flight.states = flight.states[first:]
            return flight
    raise AssertionError(f"flew {len(flight.states)} periods only in {timeout_s} s "
                         f"(TIMESYNC {'answered' if after_us is not None else 'unanswered'})")


def set_mode(gcs: MavPeer, mode: int) -> tuple[int, list[str]]:
    """MAV_CMD_DO_SET_MODE to the daemon: the COMMAND_ACK result and the STATUSTEXTs that came
    with it."""
    gcs.send(gcs.mav.command_long_encode(1, DAEMON_COMPONENT, SET_MODE, 0, 1.0, float(mode),
                                         0, 0, 0, 0, 0))
    ack = gcs.recv("COMMAND_ACK", 1.0, lambda m: m.command == SET_MODE)
    assert ack is not None, "no COMMAND_ACK for DO_SET_MODE"
    texts = []
    deadline = gcs.now() + 0.6
    while gcs.now() < deadline:
        msg = gcs.recv("STATUSTEXT", 0.1)
        if msg is not None:
            texts.append(msg.text if isinstance(msg.text, str) else msg.text.decode())
    return int(ack.result), texts


def depths(flight: Flight) -> np.ndarray:
    """The simulator's true depth of each state of a flight (m, down)."""
    return np.array([s.eta[2] for s in flight.states])


def arm(gcs: MavPeer, armed: bool = True) -> None:
    """Arm the daemon with COMMAND_LONG to component 191 and check the ACK."""
    for _ in range(10):
        gcs.send(gcs.mav.command_long_encode(1, DAEMON_COMPONENT, ARM_DISARM, 0,
                                             1.0 if armed else 0.0, 0, 0, 0, 0, 0, 0))
        ack = gcs.recv("COMMAND_ACK", 0.5, lambda m: m.command == ARM_DISARM)
        if ack is not None:
            assert ack.result == 0, ack  # MAV_RESULT_ACCEPTED
            return
    raise AssertionError("no COMMAND_ACK for the arm command")


def pilot_mapper(stack: LoopbackStack) -> PilotMapper:
    """The daemon's stick → wrench mapping, from the config file the stack wrote."""
    return PilotMapper(load_service_config(stack.daemon_config_path).pilot)


def demanded(stack: LoopbackStack, x: int = 0, y: int = 0, z: int = 500,
             r: int = 0) -> np.ndarray:
    """tau_d for the sticks, through the daemon's own config and the public pilot mapping."""
    return np.array(pilot_mapper(stack).wrench(x, y, z, r), dtype=float)


def steady_velocity(sim_config: SimConfig, state: State, axis: int) -> float:
    """The body velocity on `axis` that balances the other terms at this state.

    Steady state (M nu_dot = 0) of the simulator's model: D(nu) nu = tau - C(nu) nu - g(eta),
    with diagonal D = linear + quadratic damping from the sim config. tau is the wrench the
    simulator reports (TAU_B); the restoring term matters because surge and sway thrust tilt
    the vehicle (the thrusters sit below the centre of mass) so that weight minus buoyancy
    has a component along the axis.
    """
    body = sim_config.body
    model = SixDofModel(body)
    rhs = state.tau_b - model.coriolis(state.nu) @ state.nu - model.restoring(state.eta)
    d_lin, d_quad = body.damping_linear[axis], body.damping_quadratic[axis]
    f = float(rhs[axis])
    if d_quad == 0.0:
        return f / d_lin
    return math.copysign((-d_lin + math.sqrt(d_lin**2 + 4.0 * d_quad * abs(f))) / (2 * d_quad), f)


def angle_deg(a: np.ndarray, b: np.ndarray, dofs: list[int]) -> float:
    """Angle between two wrenches over the given DOFs (degrees)."""
    u, v = np.asarray(a, dtype=float)[dofs], np.asarray(b, dtype=float)[dofs]
    cos = float(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)))
    return math.degrees(math.acos(max(-1.0, min(1.0, cos))))


def controlled_dofs(vehicle: Vehicle) -> list[int]:
    """The DOFs some subsystem allocates."""
    return sorted({i for s in vehicle.subsystems for i in s.dofs})
