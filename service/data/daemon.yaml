# rov-thrust-allocator daemon configuration (`rovalloc run --config config/daemon.yaml`).
#
# Every key is optional except `vehicle`; unknown keys are errors.
# Relative paths are relative to this file. A bad value stops the daemon with exit status 2 and
# one line naming the file, the key and the value. Command-line options override:
# --gcs, --autopilot, --output-mode, --feasibility, --param-file, --status-file, --log-level.
#
# Every key, its type, default, bounds and meaning: docs/config-reference.md, generated from
# the declarations the daemon validates this file with (service/config/daemon_config.py).
#
# Sticks -> wrench (Fossen body frame, z down): x>0 forward -> +X; y>0 right -> +Y;
# z above neutral (up) -> -Z; r>0 -> +N (nose to starboard); s (pitch, extension) -> +M;
# t (roll, extension) -> +K. s and t are used only when MANUAL_CONTROL.enabled_extensions says so.

vehicle: bluerov2.yaml

identity:
  system_id: 1
  component_id: 191

links:
  gcs: udpin:0.0.0.0:14550
  autopilot: udpout:127.0.0.1:14555

pilot:
  gcs_system_ids: [255]
  z_mode: ardusub
  full_stick: {X: 100.0, Y: 100.0, Z: 80.0, K: 4.0, M: 0.2, N: 15.0}
  deadzone: 0.05
  expo: 0.0
  # pilot gain (ArduSub's JS_GAIN_*): a factor on the whole stick demand, stepped by buttons
  gain: {default: 0.5, min: 0.25, max: 1.0, steps: 4}
  # the daemon's joystick buttons (never passed on to ArduSub): ArduSub's own defaults for
  # the modes and the gain; arm/disarm, camera, lights stay ArduSub's
  buttons: {1: mode_manual, 2: mode_depth_hold, 3: mode_stabilize, 11: gain_up, 12: gain_down}

allocation:
  feasibility: exact
  distribution: min_norm
  compensate_coupling: true
  direction_policy: whole_wrench

output:
  mode: script
  rate_hz: 50
  channels: null
  actuator_index: 0
  source_system: auto

autopilot:
  fallback: neutral

failsafe:
  timeout_s: 1.0          # 0.1 .. 3 s, ArduSub's FS_PILOT_TIMEOUT range
  action: neutral         # or depth_hold: the assists hold depth while a depth source is valid
  hold_s: 30.0            # depth_hold: neutral after this long without the pilot

arming:
  start_armed: false
  follow_autopilot: false

parameters:
  file: /var/lib/rov-thrust-allocator/params.json

signing:
  key_file: null
  require_signing: false

telemetry:
  rate_hz: 10
  status_file: null

log_level: INFO
