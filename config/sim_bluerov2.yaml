# Simulation parameters for the standard BlueROV2 (4 vectored + 2 vertical T200), used by
# `rovalloc sim --sim-config config/sim_bluerov2.yaml`. Schema: simulator/config.py.
#
# Geometry, thrust limits, output channels and the T200 curve are NOT here: they come from the
# vehicle file below, the same one the daemon allocates for.
vehicle: bluerov2.yaml

# Hydrodynamic set: von Benzon et al. (2022), J. Mar. Sci. Eng. 10(12):1898, Table A1 (BlueROV2
# Heavy; the paper's open-source benchmark simulator). Figures as read from three independent ports that agree (ViktorNfa/bluerov2_dynamics
# BlueROV2_thruster_dyn.py; clydemcqueen/bluerov2_ignition models/bluerov2_heavy/configs.yaml;
# AndreasKing-Goks/0_THESIS RESULTS/Util/BlueROV2_param.m).
#
# Why this set: no measured set for the *standard* frame from a primary source exists. The
# candidates for it (a thesis set known only through a URDF attribution, mixed with other
# added masses; an untraceable set copied between MPC codes; a UUV-simulator set cited to a
# non-BlueROV2 source) are weaker than this peer-reviewed, identified, self-consistent set.
# It was identified on the BlueROV2 Heavy, which has the same frame, hull and fairing (hence
# comparable added mass and drag) plus two thrusters and more ballast, so mass and inertia are
# somewhat high for a standard vehicle (Blue Robotics quotes 11-12 kg in air for the standard
# frame). Mass, volume, inertia, added mass and damping are kept whole from this one set, so that the weight/buoyancy balance
# and the damping stay as identified.
#
# Exception, the centre of buoyancy: von Benzon's CB 1 cm above CG gives a righting moment of
# at most W·0.01 m ≈ 1.3 N·m, too little for the standard frame's ballast and foam (a hard sway
# or surge would roll or pitch it over, which real vehicles do not do). The CB offset is taken
# instead from the same standard-frame model as the thruster geometry in the vehicle file
# (clydemcqueen/bluerov2_ignition models/bluerov2/configs.yaml: centre of mass z = +0.011 m,
# centre of volume z = +0.060 m, base link z up), i.e. CB 0.049 m above CG (derived).
body:
  mass_kg: 13.5                  # von Benzon 2022, Table A1
  volume_m3: 0.0134              # von Benzon 2022; W - B = +0.98 N: slightly heavy, sinks slowly
  rho_kg_m3: 1000.0              # the port's default water density
  g_m_s2: 9.82                   # as used in the von Benzon port
  r_g_b_m: [0.0, 0.0, 0.0]       # CG at the body origin (von Benzon 2022)
  r_b_b_m: [0.0, 0.0, -0.049]    # CB 4.9 cm above CG, body NED (bluerov2_ignition, see above)
  inertia_cg_kg_m2: [0.26, 0.23, 0.37]  # Ix, Iy, Iz (von Benzon 2022)
  # Magnitudes (-X_udot, -Y_vdot, -Z_wdot, -K_pdot, -M_qdot, -N_rdot), von Benzon 2022
  added_mass: [6.36, 7.12, 18.68, 0.189, 0.135, 0.222]
  # Linear (-X_u, -Y_v, -Z_w, -K_p, -M_q, -N_r), von Benzon 2022
  damping_linear: [13.7, 0.0, 33.0, 0.0, 0.8, 0.0]
  # Quadratic (-X_u|u|, ..., -N_r|r|), von Benzon 2022
  damping_quadratic: [141.0, 217.0, 190.0, 1.19, 0.47, 1.5]

thrusters:
  # Chosen modelling value for the rotor's spin-up, not a measurement. For comparison, the
  # third-order thruster lag of von Benzon 2022 (as ported in ViktorNfa/bluerov2_dynamics)
  # reaches 63 % of a step in about 0.02 s (derived from its transfer function); 0.05 s is the
  # more conservative choice for large steps through a Basic ESC.
  time_constant_s: 0.05
  supply_voltage_v: null         # read the T200 curve at the vehicle file's supply voltage

# A battery that drains during the run (simulator/battery.py, docs/simulator.md): the thrusters
# produce thrust at its voltage, reported in SYS_STATUS and BATTERY_STATUS. Absent: constant.
# battery:
#   start_v: 16.8                # V at t = 0 (a charged 4S battery)
#   end_v: 13.0                  # V from drain_s on
#   drain_s: 600                 # simulation seconds, linear

timing:
  physics_rate_hz: 200           # RK4 step 5 ms
  telemetry_rate_hz: 25          # ATTITUDE, LOCAL_POSITION_NED, SERVO_OUTPUT_RAW, TAU_B
  override_timeout_s: 1.0        # PX4 flavour: neutral after 1 s without commands (ArduSub
                                 # flavour: RC_OVERRIDE_TIME, 3 s, then the last value is held)
  status_interval_s: 5.0         # one log line of speed, heading, depth, thrusts

initial:
  position_ned_m: [0.0, 0.0, 2.0]  # start 2 m deep
  attitude_deg: [0.0, 0.0, 0.0]

# The simulated ArduSub (ArduSub flavour) is as strict as ArduSub and starts from ArduSub's
# defaults: SERVO1..6_FUNCTION = Motor1..6, MAV_GCS_SYSID = 255, no RC receiver, no script.
# Give it the set-up your output mode needs here (or with --param NAME=VALUE); docs/simulator.md.
# autopilot:
#   params: {MAV_GCS_SYSID: 1, SERVO1_FUNCTION: 59, SERVO2_FUNCTION: 60, SERVO3_FUNCTION: 61,
#            SERVO4_FUNCTION: 62, SERVO5_FUNCTION: 63, SERVO6_FUNCTION: 64}  # passthrough
#   rc_receiver: none            # none | neutral | no_pulse
#   script: false                # rovalloc.lua installed (it runs with SCR_ENABLE: 1)
#   ftp_root: null               # directory served over MAVLink FTP; null: in memory
