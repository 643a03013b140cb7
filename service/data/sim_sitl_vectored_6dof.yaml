# ArduPilot SITL's submarine, "vectored_6dof" frame (libraries/SITL/SIM_Submarine.cpp, the frame
# ArduPilot's sub-6dof.parm sets up): the body of sim_sitl_vectored.yaml with four verticals, a
# plant the assists were not tuned on. Fly it with the daemon's bluerov2_heavy.yaml allocation
# (the mismatch is the point: that file's horizontals sit 8.5 cm below the centre of mass, SITL's
# act at it): `rovalloc sim --sim-config config/sim_sitl_vectored_6dof.yaml` accepts channels 1-8.
# Figures: reference notes ardusub-control-and-sitl-physics.md §4; the body's derivations are in
# sim_sitl_vectored.yaml.
vehicle: sitl_vectored_6dof.yaml

body:
  # SITL divides thrust and drag by 10.5 kg, buoyancy and inertia use 16.76 kg (a 0.2 m sphere
  # of 500 kg/m³). One mass here: 10.5 kg, so that thrust and drag accelerate as in SITL.
  mass_kg: 10.5
  # Net buoyancy: SITL's SIM_BUOYANCY (default 1 N) is divided by 16.76 kg, 0.060 m/s² up; on
  # 10.5 kg that acceleration is 0.63 N, the thrust a hold needs in SITL (derived).
  # volume = (m g + 0.63 N) / (rho g)
  volume_m3: 0.0103163
  # SITL's barometer converts depth with 1024 kg/m³ and ArduSub back with 1000 (BARO_SPEC_GRAV
  # 1.0): pressure read as depth is 2.4 % deep, as SITL's. (Its drag uses 1023.6; the drag is
  # given as coefficients below.)
  rho_kg_m3: 1024.0
  g_m_s2: 9.80665                # ArduPilot's GRAVITY_MSS
  r_g_b_m: [0.0, 0.0, 0.0]
  # SITL's righting moment, about 6·sin(tilt) N·m in roll and pitch: B·BG = 6 N·m with
  # B = 103.6 N gives the CB 5.79 cm above the CG (derived).
  r_b_b_m: [0.0, 0.0, -0.0579]
  inertia_cg_kg_m2: [0.268, 0.268, 0.268]  # SITL: 0.268 kg·m² on every axis
  added_mass: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # SITL models none
  damping_linear: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # SITL's drag is quadratic only
  # ½ rho A C_d with rho 1023.6, A 0.0674 m², C_d 1.4 / 1.8 / 2.0 (x / y / z); rotational
  # 7.08 N·m/(rad/s)² on every axis (SITL: 26.4 rad/s² per (rad/s)² on 0.268 kg·m²)
  damping_quadratic: [48.3, 62.1, 69.0, 7.08, 7.08, 7.08]

thrusters:
  time_constant_s: 0.0           # SITL has no motor lag
  supply_voltage_v: null

plant:
  # SITL gives each horizontal thruster forward and lateral factors of 1: a force of √2 times its
  # thrust, which a 45° thruster of the geometry file gets only with this scale (see there).
  thrust_scale_by_thruster: [1.41421356, 1.41421356, 1.41421356, 1.41421356, 1.0, 1.0, 1.0, 1.0]

timing:
  # SITL integrates at 1200 Hz; 400 Hz here keeps the stiff quadratic rotational drag (time
  # constant 0.268 / (2 · 7.08 · |r|) s, 7 ms at the 2.7 rad/s of full yaw) well resolved.
  physics_rate_hz: 400
  telemetry_rate_hz: 25

initial:
  position_ned_m: [0.0, 0.0, 2.0]  # 2 m deep, well below SITL's 0.25 m of partial buoyancy
  attitude_deg: [0.0, 0.0, 0.0]
