# BlueROV2 Heavy: 4 vectored horizontal + 4 vertical T200 (ArduSub VECTORED_6DOF numbering),
# allocated as one 6-DOF subsystem.
#
# Body frame as in Fossen: x forward, y starboard, z down, origin at the centre of mass.
# Positions: von Benzon et al. 2022 (JMSE 10(12):1898), as coded in
#   ViktorNfa/bluerov2_dynamics : BlueROV2_thruster_dyn.py (body NED), collected in the reference
#   notes bluerov2-t200.md §2.3: horizontals at (±0.156, ±0.111, +0.085) m, verticals at
#   (±0.120, ±0.218, 0) m. Cross-checked there against Wu 2018's allocation matrix
#   (OsloMet-OceanLab/BlueROV2 : BlueRov_m_script.m): yaw arm 0.1888, roll 0.218, pitch 0.120.
# Placement: PX4/PX4-Autopilot : docs/*/frames_sub/bluerov2.md (MAIN1 bow-starboard horizontal,
#   2 bow-port, 3 stern-starboard, 4 stern-port, 5 bow-starboard vertical, 6 bow-port,
#   7 stern-starboard, 8 stern-port).
# Directions: the force of a positive command, chosen to match the ArduSub VECTORED_6DOF motor
#   factors (ArduPilot/ardupilot : libraries/AP_Motors/AP_Motors6DOF.cpp, bluerov2-t200.md §2.1);
#   von Benzon's own direction signs differ (his positive thrust is ArduSub's negative).
# Limits: T200 at 16 V, Blue Robotics "T200 Public Performance Data 10-20V September 2019".

name: bluerov2_heavy
supply_voltage_v: 16.0
pwm: {min_us: 1100, neutral_us: 1500, max_us: 1900}
curve_table: t200-performance-10-20V.csv

thruster_defaults:
  f_max_n: 51.4
  f_min_n: -39.9
  curve: t200
  reversed: false

thrusters:
  - {name: front_right, channel: 1, r_b_m: [0.156, 0.111, 0.085], d_b: [-0.70710678, 0.70710678, 0.0]}
  - {name: front_left, channel: 2, r_b_m: [0.156, -0.111, 0.085], d_b: [-0.70710678, -0.70710678, 0.0]}
  - {name: rear_right, channel: 3, r_b_m: [-0.156, 0.111, 0.085], d_b: [0.70710678, 0.70710678, 0.0]}
  - {name: rear_left, channel: 4, r_b_m: [-0.156, -0.111, 0.085], d_b: [0.70710678, -0.70710678, 0.0]}
  - {name: vertical_front_right, channel: 5, r_b_m: [0.120, 0.218, 0.0], d_b: [0.0, 0.0, 1.0]}
  - {name: vertical_front_left, channel: 6, r_b_m: [0.120, -0.218, 0.0], d_b: [0.0, 0.0, 1.0]}
  - {name: vertical_rear_right, channel: 7, r_b_m: [-0.120, 0.218, 0.0], d_b: [0.0, 0.0, 1.0]}
  - {name: vertical_rear_left, channel: 8, r_b_m: [-0.120, -0.218, 0.0], d_b: [0.0, 0.0, 1.0]}

subsystems:
  - name: all
    dofs: [X, Y, Z, K, M, N]
    thrusters: [front_right, front_left, rear_right, rear_left,
                vertical_front_right, vertical_front_left, vertical_rear_right, vertical_rear_left]

# What the pilot assists' loops are designed on (docs/assist.md §2), the hydrodynamic set of
# config/sim_bluerov2.yaml: von Benzon et al. (2022), J. Mar. Sci. Eng. 10(12):1898, Table A1
# (identified on the BlueROV2 Heavy, the same hull and fairing). A vehicle that is heavier,
# lighter or carries a payload gives its own figures here and gets the same closed loops.
dynamics:
  mass_kg: 13.5
  inertia_kg_m2: [0.26, 0.23, 0.37]
  added_mass: [6.36, 7.12, 18.68, 0.189, 0.135, 0.222]
  thruster_time_constant_s: 0.05   # the simulator's spin-up lag (config/sim_bluerov2.yaml)
