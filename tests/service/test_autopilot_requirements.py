"""Autopilot rules: a working ArduSub set-up per output mode passes, each broken one is named."""

from __future__ import annotations

from pathlib import Path

from allocator import load_vehicle
from service.autopilot.requirements import (
    DaemonSettings,
    Finding,
    evaluate,
    fatal,
    required_parameters,
    settings_from_config,
)
from service.config.daemon_config import Fallback, OutputMode, load_service_config

REPO = Path(__file__).resolve().parents[2]
OUTPUTS = (1, 2, 3, 4, 5, 6)
MAV_AUTOPILOT_PX4 = 12


def settings(mode: OutputMode, **changes: object) -> DaemonSettings:
    base: dict[str, object] = {
        "mode": mode, "system_id": 1, "component_id": 191, "output_rate_hz": 50.0,
        "thruster_outputs": OUTPUTS, "script_version": 1.0, "pwm_range_us": (1100.0, 1900.0),
        "frame_config": 1, "gcs_system_ids": (255,),
    }
    if mode is OutputMode.RC_OVERRIDE:
        base["rc_channels"] = (9, 10, 11, 12, 13, 14)
    base.update(changes)
    return DaemonSettings(**base)  # type: ignore[arg-type]


def script_params(**changes: float | None) -> dict[str, float | None]:
    """The documented script set-up: stock ArduSub + SCR_ENABLE + our script at its defaults."""
    p: dict[str, float | None] = {
        "SCR_ENABLE": 1, "RVA_VER": 1.0, "RVA_SYSID": 0, "RVA_COMPID": 191, "RVA_HOLD_MS": 200,
        "RVA_FALLBACK": 0, "RVA_OUT_MASK": 63, "RVA_PWM_MIN": 1100, "RVA_PWM_MAX": 1900,
        "MAV_SYSID": 1, "MAV_GCS_SYSID": 255, "FRAME_CONFIG": 1,
        **{f"SERVO{n}_FUNCTION": 32 + n for n in OUTPUTS},
    }
    p.update(changes)
    return p


def by_param(findings: list[Finding]) -> dict[str, Finding]:
    return {f.parameter: f for f in findings}


def test_documented_script_setup_has_no_finding() -> None:
    s = settings(OutputMode.SCRIPT)
    assert evaluate(s, script_params()) == []
    names = required_parameters(s)
    assert {"SCR_ENABLE", "RVA_VER", "MAV_GCS_SYSID", "SERVO6_FUNCTION", "FRAME_CONFIG"} <= set(
        names
    )


def test_script_not_running_is_one_finding_not_seven() -> None:
    missing = {k: None for k in script_params() if k.startswith("RVA_")}
    found = by_param(evaluate(settings(OutputMode.SCRIPT), script_params(SCR_ENABLE=0, **missing)))
    assert set(found) == {"SCR_ENABLE", "RVA_VER"}
    assert found["SCR_ENABLE"].needed_value == 1 and found["SCR_ENABLE"].needs_reboot
    assert "not running" in found["RVA_VER"].reason and found["RVA_VER"].fatal


def test_script_rules_name_each_mismatch() -> None:
    params = script_params(RVA_VER=0.5, RVA_SYSID=7, RVA_COMPID=190, RVA_HOLD_MS=50,
                           RVA_FALLBACK=1, RVA_OUT_MASK=15, MAV_GCS_SYSID=1, SERVO5_FUNCTION=59)
    found = by_param(evaluate(settings(OutputMode.SCRIPT), params))
    assert set(found) == {"RVA_VER", "RVA_SYSID", "RVA_COMPID", "RVA_HOLD_MS", "RVA_FALLBACK",
                          "RVA_OUT_MASK", "MAV_GCS_SYSID", "SERVO5_FUNCTION"}
    assert all(f.fatal for f in found.values())
    assert found["RVA_HOLD_MS"].needed_value == 200
    assert found["RVA_OUT_MASK"].needed_value == 63
    assert found["SERVO5_FUNCTION"].needed_value == 37
    assert "RCIN9" in found["SERVO5_FUNCTION"].reason
    assert "SERVO5_FUNCTION is 59, needs" in found["SERVO5_FUNCTION"].text()


def test_hold_bounds_follow_the_output_rate() -> None:
    # 20 Hz: 5 periods are 250 ms, so the default 200 ms hold is too short
    slow = settings(OutputMode.SCRIPT, output_rate_hz=20.0)
    [hold] = evaluate(slow, script_params())
    assert hold.parameter == "RVA_HOLD_MS" and hold.needed_value == 250
    assert evaluate(slow, script_params(RVA_HOLD_MS=250)) == []
    [long] = evaluate(settings(OutputMode.SCRIPT), script_params(RVA_HOLD_MS=401))
    assert "too long" in long.reason
    [none_fits] = evaluate(settings(OutputMode.SCRIPT, output_rate_hz=10.0), script_params())
    assert none_fits.needed_value is None and "12.5 Hz" in none_fits.reason


def test_fallback_must_agree_and_frame_matters_most_with_autopilot_fallback() -> None:
    auto = settings(OutputMode.SCRIPT, fallback=Fallback.AUTOPILOT)
    [fb] = evaluate(auto, script_params())
    assert fb.parameter == "RVA_FALLBACK" and fb.needed_value == 1
    assert evaluate(auto, script_params(RVA_FALLBACK=1)) == []
    [frame] = evaluate(auto, script_params(RVA_FALLBACK=1, FRAME_CONFIG=0))
    assert frame.fatal
    [frame] = evaluate(settings(OutputMode.SCRIPT), script_params(FRAME_CONFIG=0))
    assert not frame.fatal  # neutral fallback: the mixer only flies before our first frame


def test_older_firmware_parameter_names() -> None:
    params = script_params(MAV_SYSID=None, MAV_GCS_SYSID=None, SYSID_THISMAV=1, SYSID_MYGCS=1)
    [gcs] = evaluate(settings(OutputMode.SCRIPT), params)
    assert gcs.parameter == "SYSID_MYGCS"


def test_rc_override_passthrough_rules() -> None:
    good: dict[str, float | None] = {
        "MAV_GCS_SYSID": 255, "RC_OVERRIDE_TIME": 3,
        **{f"SERVO{n}_FUNCTION": 58 + n for n in OUTPUTS},
    }
    auto = settings(OutputMode.RC_OVERRIDE)  # source_system None: whatever MAV_GCS_SYSID says
    [risk] = evaluate(auto, good)
    assert risk.parameter == "RC_OVERRIDE_TIME" and not risk.fatal and "held" in risk.reason
    motors = {**good, **{f"SERVO{n}_FUNCTION": 32 + n for n in OUTPUTS}}
    found = fatal(evaluate(auto, motors))
    assert [f.parameter for f in found] == [f"SERVO{n}_FUNCTION" for n in OUTPUTS]
    assert found[0].needed_value == 59
    [sysid] = fatal(evaluate(settings(OutputMode.RC_OVERRIDE, source_system=1), good))
    assert sysid.parameter == "MAV_GCS_SYSID" and sysid.needed_value == 1
    [unknown] = fatal(evaluate(auto, {**good, "MAV_GCS_SYSID": None}))
    assert unknown.found is None
    [off] = fatal(evaluate(auto, {**good, "RC_OVERRIDE_TIME": 0}))
    assert off.parameter == "RC_OVERRIDE_TIME"


def test_servo_mode_refuses_motor_outputs() -> None:
    params: dict[str, float | None] = {f"SERVO{n}_FUNCTION": 32 + n for n in OUTPUTS}
    params["SERVO1_FUNCTION"] = 0
    params["SERVO2_FUNCTION"] = 60
    found = evaluate(settings(OutputMode.SERVO), params)
    assert [f.parameter for f in found] == [f"SERVO{n}_FUNCTION" for n in (3, 4, 5, 6)]
    assert all(f.fatal and "Motor" in f.reason for f in found)


def test_actuator_mode_refused_on_ardupilot_only() -> None:
    [refused] = evaluate(settings(OutputMode.ACTUATOR), {})
    assert refused.fatal and "UNSUPPORTED" in refused.reason
    assert evaluate(settings(OutputMode.ACTUATOR), {}, autopilot_type=MAV_AUTOPILOT_PX4) == []
    [script] = evaluate(settings(OutputMode.SCRIPT), {}, autopilot_type=MAV_AUTOPILOT_PX4)
    assert script.fatal


def test_settings_from_the_shipped_config() -> None:
    config = load_service_config(REPO / "config" / "daemon.yaml")
    vehicle = load_vehicle(config.vehicle_path)
    s = settings_from_config(config, vehicle, script_version=1.0)
    assert s.mode is OutputMode.SCRIPT
    assert s.thruster_outputs == OUTPUTS and s.frame_config == 1
    assert s.shared_buttons == ()  # two links: the daemon clears its buttons itself
    assert evaluate(s, script_params()) == []


def test_failsafe_depth_hold_is_told_that_ardusub_disarms_on_its_own_pilot_failsafe() -> None:
    plain = settings(OutputMode.SCRIPT)
    hold = settings(OutputMode.SCRIPT, failsafe_holds_depth=True)
    assert "FS_PILOT_INPUT" not in required_parameters(plain)
    assert "FS_PILOT_INPUT" in required_parameters(hold)
    assert evaluate(plain, script_params(FS_PILOT_INPUT=2)) == []
    found = by_param(evaluate(hold, script_params(FS_PILOT_INPUT=2)))["FS_PILOT_INPUT"]
    assert not found.fatal and found.needed_value == 1  # a warning: neutral is still safe
    assert "ends the failsafe depth hold" in found.text()
    assert evaluate(hold, script_params(FS_PILOT_INPUT=1)) == []


def test_behind_a_router_ardusub_must_leave_the_daemons_buttons_alone(tmp_path: Path) -> None:
    shared = settings(OutputMode.SCRIPT, shared_buttons=((1, "mode_manual"), (11, "gain_up")))
    assert {"BTN1_FUNCTION", "BTN11_FUNCTION"} <= set(required_parameters(shared))
    # ArduSub's defaults (ArduSub/joystick.cpp): 1 mode_manual (5), 11 gain_inc (42)
    found = by_param(evaluate(shared, script_params(BTN1_FUNCTION=5, BTN11_FUNCTION=42)))
    assert set(found) == {"BTN1_FUNCTION", "BTN11_FUNCTION"}
    assert not any(f.fatal for f in found.values())  # both act: confusing, not unsafe
    gain = found["BTN11_FUNCTION"]
    assert gain.needed_value == 0 and "gain_up" in gain.reason
    # disabled there, or not readable (a firmware with fewer buttons): nothing to say
    assert evaluate(shared, script_params(BTN1_FUNCTION=0, BTN11_FUNCTION=None)) == []
    # a link of its own: the daemon clears its buttons from what it passes on
    separate = settings(OutputMode.SCRIPT)
    assert not any(n.startswith("BTN") for n in required_parameters(separate))
    assert evaluate(separate, script_params(BTN1_FUNCTION=5, BTN11_FUNCTION=42)) == []
    # from a config: shared when both links have one URL
    raw = (REPO / "config" / "daemon.yaml").read_text().replace(
        "vehicle: bluerov2.yaml", f"vehicle: {REPO / 'config' / 'bluerov2.yaml'}").replace(
        "autopilot: udpout:127.0.0.1:14555", "autopilot: udpin:0.0.0.0:14550")
    (tmp_path / "daemon.yaml").write_text(raw)
    config = load_service_config(tmp_path / "daemon.yaml")
    s = settings_from_config(config, load_vehicle(config.vehicle_path))
    assert [n for n, _ in s.shared_buttons] == [1, 2, 3, 11, 12]
