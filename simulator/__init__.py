"""Loopback vehicle simulator: a fake ArduSub/PX4 autopilot on MAVLink in front of a 6-DOF model.

``rovalloc sim --config config/sim_bluerov2.yaml --listen udpin:127.0.0.1:14560`` (or
``python -m simulator`` with the same options) acts as the autopilot the daemon drives.

Layers, each usable alone:

- :mod:`simulator.dynamics`: Fossen 6-DOF rigid body with added mass, Coriolis, damping and
  restoring forces, RK4 (pure numpy).
- :mod:`simulator.thrusters`: applied PWM → T200 thrust (the allocator's curve) with a
  first-order lag; ``tau = B f`` from the vehicle's geometry.
- :mod:`simulator.commands`: per-channel PWM commands with the override timeout.
- :mod:`simulator.simulation`: the deterministic core combining the three.
- :mod:`simulator.config`: the simulation YAML (hydrodynamics, timing, lag), validated.
- :mod:`simulator.autopilot`, :mod:`simulator.telemetry`: the MAVLink side.

Published telemetry (to every peer that sent a valid frame): HEARTBEAT (1 Hz,
MAV_TYPE_SUBMARINE, component 1), ATTITUDE, LOCAL_POSITION_NED, SERVO_OUTPUT_RAW (PWM applied
per output channel) and DEBUG_FLOAT_ARRAY named ``"TAU_B"``, array_id 1: data[0:6] = applied
body wrench X Y Z K M N (N, N·m), data[6:6+n] = thrust per thruster (N). See
:mod:`simulator.autopilot` for the accepted commands and the exact lockstep rule.
"""

from simulator.autopilot import AutopilotCounters, AutopilotOptions, SimAutopilot
from simulator.commands import ChannelCommands, pwm_from_normalised
from simulator.config import (
    InitialState,
    SimConfig,
    ThrusterModelConfig,
    TimingConfig,
    load_sim_config,
    parse_sim_config,
)
from simulator.dynamics import BodyParameters, SixDofModel
from simulator.errors import SimConfigError, SimulatorError
from simulator.simulation import SimState, Simulation
from simulator.telemetry import TAU_B_ARRAY_ID, TAU_B_NAME, Flavour
from simulator.thrusters import ThrusterBank

__all__ = [
    "TAU_B_ARRAY_ID",
    "TAU_B_NAME",
    "AutopilotCounters",
    "AutopilotOptions",
    "BodyParameters",
    "ChannelCommands",
    "Flavour",
    "InitialState",
    "SimAutopilot",
    "SimConfig",
    "SimConfigError",
    "SimState",
    "Simulation",
    "SimulatorError",
    "SixDofModel",
    "ThrusterBank",
    "ThrusterModelConfig",
    "TimingConfig",
    "load_sim_config",
    "parse_sim_config",
    "pwm_from_normalised",
]
