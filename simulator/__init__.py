"""Loopback vehicle simulator: a fake ArduSub/PX4 autopilot on MAVLink in front of a 6-DOF model.

``rovalloc sim --sim-config config/sim_bluerov2.yaml --listen udpin:127.0.0.1:14560`` (or
``python -m simulator`` with the same options) acts as the autopilot the daemon drives.

Layers, each usable alone:

- :mod:`simulator.dynamics`: Fossen 6-DOF rigid body with added mass, Coriolis, damping and
  restoring forces, RK4 (pure numpy).
- :mod:`simulator.thrusters`: applied PWM → T200 thrust (the allocator's curve) with a
  first-order lag; ``tau = B f`` from the vehicle's geometry.
- :mod:`simulator.commands`: output stages; the PX4 flavour's held commands with a timeout.
- :mod:`simulator.simulation`: the deterministic core combining the three.
- :mod:`simulator.config`: the simulation YAML (hydrodynamics, timing, lag, the autopilot's
  set-up, a ``plant:`` variation of the body and thrust), validated.
- :mod:`simulator.ardusub`: ArduSub's rules (who it listens to, RC overrides and their hold,
  its mixer and joystick buttons, outputs by ``SERVOn_FUNCTION``, DO_SET_SERVO refusals,
  reboot) and the contract of our ``rovalloc.lua`` script; :mod:`simulator.lenient`: the PX4
  flavour's take-everything command handling.
- :mod:`simulator.base`: the bottom layer every part builds on: the error base
  (:mod:`simulator.base.errors`) and typed parameters (:mod:`simulator.base.params`);
  :mod:`simulator.param_protocol`: the MAVLink parameter protocol; :mod:`simulator.ftp`:
  MAVLink FTP over a small file system.
- :mod:`simulator.autopilot`, :mod:`simulator.telemetry`: the MAVLink side.

Published telemetry (to every peer that sent a valid frame): HEARTBEAT (1 Hz,
MAV_TYPE_SUBMARINE, component 1), ATTITUDE, LOCAL_POSITION_NED, SERVO_OUTPUT_RAW (what each
output carries, 0 = no pulse) and DEBUG_FLOAT_ARRAY named ``"TAU_B"``, array_id 1:
data[0:6] = applied body wrench X Y Z K M N (N, N·m), data[6:6+n] = thrust per thruster (N). See
:mod:`simulator.autopilot` for the accepted commands and the exact lockstep rule.
"""

from simulator.ardusub import ArduSubVehicle, RcReceiver, ScriptModel
from simulator.autopilot import AutopilotCounters, AutopilotOptions, SimAutopilot
from simulator.base.errors import SimConfigError, SimulatorError
from simulator.base.params import ParamSpec, ParamStore, ParamType
from simulator.commands import ChannelCommands, HeldCommandOutputs, OutputStage, pwm_from_normalised
from simulator.config import (
    AutopilotConfig,
    InitialState,
    PlantSection,
    SimConfig,
    ThrusterModelConfig,
    TimingConfig,
    load_sim_config,
    parse_sim_config,
)
from simulator.dynamics import BodyParameters, SixDofModel
from simulator.simulation import SimState, Simulation
from simulator.telemetry import TAU_B_ARRAY_ID, TAU_B_NAME, Flavour
from simulator.thrusters import ThrusterBank

__all__ = [
    "TAU_B_ARRAY_ID",
    "TAU_B_NAME",
    "ArduSubVehicle",
    "AutopilotConfig",
    "AutopilotCounters",
    "AutopilotOptions",
    "BodyParameters",
    "ChannelCommands",
    "Flavour",
    "HeldCommandOutputs",
    "InitialState",
    "OutputStage",
    "ParamSpec",
    "ParamStore",
    "ParamType",
    "PlantSection",
    "RcReceiver",
    "ScriptModel",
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
