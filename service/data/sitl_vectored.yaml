# ArduPilot SITL's submarine ("vectored" frame, libraries/SITL/SIM_Submarine.cpp) as a geometry:
# the plant of config/sim_sitl_vectored.yaml. The daemon allocates for bluerov2.yaml, not this.
#
# SITL has no geometry: each thruster's thrust is multiplied by the ArduSub VECTORED motor
# factors (ArduPilot/ardupilot : libraries/AP_Motors/AP_Motors6DOF.cpp), forces divided by the
# mass and torques taken with one 0.25 m arm for every axis (reference notes
# ardusub-control-and-sitl-physics.md §4). Positions and directions below give the same body
# wrench per thruster, in ArduSub's numbering and signs (the order and channels of bluerov2.yaml):
#   horizontals: forward and lateral factors ±1 each, yaw ±1, no roll, pitch or throttle. A
#     45° unit direction carries 1/√2 of its thrust on each axis, so the simulation file gives
#     these four a thrust scale of √2 (plant.thrust_scale_by_thruster): then forward and lateral
#     are ±F each, as in SITL, and a yaw arm of 0.25/√2 m (x = y = ±0.125 m) gives ±0.25·F N·m.
#     z = 0: no roll or pitch from them.
#   verticals: throttle factor -1 (a positive command pushes down), roll ±1: at y = ±0.25 m,
#     x = z = 0 (no pitch, as the vectored frame).
# Thrust: sitl-submarine-thrust.csv (F = 51.48·u·|u| N, dead zone 1475-1525 µs, symmetric).

name: sitl_vectored
supply_voltage_v: 16.0             # SITL's thrust does not depend on it (the table repeats)
pwm: {min_us: 1100, neutral_us: 1500, max_us: 1900}  # ArduSub's MOT_PWM range
curve_table: sitl-submarine-thrust.csv

thruster_defaults:
  f_max_n: 51.48
  f_min_n: -51.48
  reversed: false

thrusters:
  - {name: front_right, channel: 1, r_b_m: [0.125, 0.125, 0.0], d_b: [-0.70710678, 0.70710678, 0.0]}
  - {name: front_left, channel: 2, r_b_m: [0.125, -0.125, 0.0], d_b: [-0.70710678, -0.70710678, 0.0]}
  - {name: rear_right, channel: 3, r_b_m: [-0.125, 0.125, 0.0], d_b: [0.70710678, 0.70710678, 0.0]}
  - {name: rear_left, channel: 4, r_b_m: [-0.125, -0.125, 0.0], d_b: [0.70710678, -0.70710678, 0.0]}
  - {name: vertical_right, channel: 5, r_b_m: [0.0, 0.25, 0.0], d_b: [0.0, 0.0, 1.0]}
  - {name: vertical_left, channel: 6, r_b_m: [0.0, -0.25, 0.0], d_b: [0.0, 0.0, 1.0]}

subsystems:
  - {name: horizontal, dofs: [X, Y, N], thrusters: [front_right, front_left, rear_right, rear_left]}
  - {name: vertical, dofs: [Z, K], thrusters: [vertical_right, vertical_left]}

# SITL's body as the assists' loop design reads it (docs/assist.md §2), the figures of
# sim_sitl_vectored.yaml: thrust and drag divided by 10.5 kg, 0.268 kg·m² on every axis, no
# added mass, no motor lag.
dynamics:
  mass_kg: 10.5
  inertia_kg_m2: [0.268, 0.268, 0.268]
  added_mass: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  thruster_time_constant_s: 0.0
