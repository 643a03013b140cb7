# BlueROV2, standard frame: 4 vectored horizontal + 2 vertical T200 (ArduSub VECTORED numbering).
#
# Body frame as in Fossen: x forward, y starboard, z down, origin at the centre of mass.
# Positions: the standard-frame model of Robotic-Decision-Making-Lab/blue :
#   blue_description/description/bluerov2/urdf.xacro (the same numbers in
#   clydemcqueen/bluerov2_ignition : models/bluerov2/configs.yaml), collected in the reference
#   notes bluerov2-t200.md §2.2 (geometry B). That model is given relative to its base link in
#   x fwd / y left / z up and also gives the centre of mass (z = +0.011 m) and the centre of
#   volume (z = +0.060 m); here y and z are negated and the positions are taken relative to the
#   centre of mass (derived: z_FRD = -(z_FLU - 0.011)). The simulator's buoyancy offset comes
#   from the same model, so allocation and simulation share one self-consistent geometry.
#   (Geometry A of the same notes puts the horizontals 7 cm below the centre of mass but gives
#   no centre of buoyancy to go with it.) No primary Blue Robotics table of positions exists.
# Directions: the force of a positive command (PWM above 1500 µs), derived in bluerov2-t200.md
#   §2.2 so that they match the ArduSub VECTORED motor factors
#   (ArduPilot/ardupilot : libraries/AP_Motors/AP_Motors6DOF.cpp, §2.1): motor 1 forward -1,
#   lateral +1, yaw +1, ...; verticals push down for a positive command (throttle factor -1).
# Limits: T200 at 16 V, Blue Robotics "T200 Public Performance Data 10-20V September 2019"
#   (t200-performance-10-20V.csv): +51.4 N at 1900 µs, -39.9 N at 1100 µs.

name: bluerov2
supply_voltage_v: 16.0
pwm: {min_us: 1100, neutral_us: 1500, max_us: 1900}
curve_table: t200-performance-10-20V.csv

thruster_defaults:
  f_max_n: 51.4
  f_min_n: -39.9
  curve: t200
  reversed: false

thrusters:
  - {name: front_right, channel: 1, r_b_m: [0.14, 0.092, 0.011], d_b: [-0.70710678, 0.70710678, 0.0]}
  - {name: front_left, channel: 2, r_b_m: [0.14, -0.092, 0.011], d_b: [-0.70710678, -0.70710678, 0.0]}
  - {name: rear_right, channel: 3, r_b_m: [-0.15, 0.092, 0.011], d_b: [0.70710678, 0.70710678, 0.0]}
  - {name: rear_left, channel: 4, r_b_m: [-0.15, -0.092, 0.011], d_b: [0.70710678, -0.70710678, 0.0]}
  - {name: vertical_right, channel: 5, r_b_m: [0.0, 0.109, -0.066], d_b: [0.0, 0.0, 1.0]}
  - {name: vertical_left, channel: 6, r_b_m: [0.0, -0.109, -0.066], d_b: [0.0, 0.0, 1.0]}

# Garus (2010) splits the vehicle into a horizontal (X, Y, N) and a vertical subsystem. Pitch (M)
# has no thrusters of its own on this frame: the verticals sit abeam of the centre of mass.
subsystems:
  - {name: horizontal, dofs: [X, Y, N], thrusters: [front_right, front_left, rear_right, rear_left]}
  - {name: vertical, dofs: [Z, K], thrusters: [vertical_right, vertical_left]}

# What the pilot assists' loops are designed on (docs/assist.md §2), the hydrodynamic set of
# config/sim_bluerov2.yaml: von Benzon et al. (2022), J. Mar. Sci. Eng. 10(12):1898, Table A1
# (identified on the BlueROV2 Heavy, the same hull and fairing). A vehicle that is heavier,
# lighter or carries a payload gives its own figures here and gets the same closed loops.
dynamics:
  mass_kg: 13.5
  inertia_kg_m2: [0.26, 0.23, 0.37]
  added_mass: [6.36, 7.12, 18.68, 0.189, 0.135, 0.222]
  thruster_time_constant_s: 0.05   # the simulator's spin-up lag (config/sim_bluerov2.yaml)
