# ArduPilot SITL's submarine ("vectored_6dof" frame, libraries/SITL/SIM_Submarine.cpp) as a
# geometry: the plant of config/sim_sitl_vectored_6dof.yaml. The daemon allocates for
# bluerov2_heavy.yaml, not this.
#
# As sitl_vectored.yaml (which explains the horizontals' positions and the √2 thrust scale), with
# the four verticals of the ArduSub VECTORED_6DOF motor factors (ArduPilot/ardupilot :
# libraries/AP_Motors/AP_Motors6DOF.cpp; reference notes ardusub-control-and-sitl-physics.md §4):
# throttle -1 (a positive command pushes down), roll and pitch ±1 each, every torque on SITL's one
# 0.25 m arm: at x = ±0.25 m, y = ±0.25 m, z = 0, in bluerov2_heavy.yaml's order and channels
# (5 bow-starboard, 6 bow-port, 7 stern-starboard, 8 stern-port).
# Thrust: sitl-submarine-thrust.csv (F = 51.48·u·|u| N, dead zone 1475-1525 µs, symmetric).

name: sitl_vectored_6dof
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
  - {name: vertical_front_right, channel: 5, r_b_m: [0.25, 0.25, 0.0], d_b: [0.0, 0.0, 1.0]}
  - {name: vertical_front_left, channel: 6, r_b_m: [0.25, -0.25, 0.0], d_b: [0.0, 0.0, 1.0]}
  - {name: vertical_rear_right, channel: 7, r_b_m: [-0.25, 0.25, 0.0], d_b: [0.0, 0.0, 1.0]}
  - {name: vertical_rear_left, channel: 8, r_b_m: [-0.25, -0.25, 0.0], d_b: [0.0, 0.0, 1.0]}

subsystems:
  - name: all
    dofs: [X, Y, Z, K, M, N]
    thrusters: [front_right, front_left, rear_right, rear_left,
                vertical_front_right, vertical_front_left, vertical_rear_right, vertical_rear_left]

# SITL's body as the assists' loop design reads it (docs/assist.md §2), the figures of
# sim_sitl_vectored_6dof.yaml.
dynamics:
  mass_kg: 10.5
  inertia_kg_m2: [0.268, 0.268, 0.268]
  added_mass: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  thruster_time_constant_s: 0.0
