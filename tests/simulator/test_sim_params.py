"""The simulated ArduSub's parameters over the MAVLink parameter protocol, on real UDP."""

from __future__ import annotations

import asyncio
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge import rc_channels_override
from simulator.autopilot import AutopilotOptions, SimAutopilot
from simulator.base.errors import SimConfigError
from simulator.config import load_sim_config
from tests.simulator.sim_helpers import PASSTHROUGH, GcsPeer

REPO = Path(__file__).resolve().parents[2]
SIM_FILE = REPO / "config" / "sim_bluerov2.yaml"
INT8, INT16 = mavlink2.MAV_PARAM_TYPE_INT8, mavlink2.MAV_PARAM_TYPE_INT16
REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32


def name_of(msg: Any) -> str:
    return str(msg.param_id).split("\x00", 1)[0]


def read(peer: GcsPeer, name: str = "", index: int = -1, target: int = 1) -> None:
    peer.send(mavlink2.MAVLink_param_request_read_message(target, 1, name.encode(), index))


def set_param(peer: GcsPeer, name: str, value: float, ptype: int = REAL32) -> None:
    peer.send(mavlink2.MAVLink_param_set_message(1, 1, name.encode(), value, ptype))


async def test_read_by_name_and_by_index_with_ardupilot_types(start_sim: Any) -> None:
    sim, peer = await start_sim(lockstep=True)
    read(peer, "MAV_GCS_SYSID")
    gcs = await peer.wait_for("PARAM_VALUE")
    assert (name_of(gcs), gcs.param_value, gcs.param_type) == ("MAV_GCS_SYSID", 255.0, INT16)
    assert gcs.param_index == 65535  # by name: the request's index (-1), as ArduPilot
    read(peer, "RC_OVERRIDE_TIME")
    rc = await peer.wait_for("PARAM_VALUE")
    assert (rc.param_value, rc.param_type) == (3.0, REAL32)
    store = sim.ardusub_parts.params
    index = store.index_of("SERVO1_FUNCTION")
    read(peer, index=index)
    servo = await peer.wait_for("PARAM_VALUE")
    assert (name_of(servo), servo.param_value, servo.param_index) == (
        "SERVO1_FUNCTION", 33.0, index)
    assert servo.param_count == store.count


async def test_defaults_of_the_parameters_that_decide_the_outputs(start_sim: Any) -> None:
    _, peer = await start_sim(lockstep=True)
    want = {"MAV_SYSID": 1, "MAV_GCS_SYSID": 255, "SERVO1_FUNCTION": 33, "SERVO6_FUNCTION": 38,
            "SERVO7_FUNCTION": 0, "SERVO16_FUNCTION": 0, "SERVO3_MIN": 1100, "SERVO3_MAX": 1900,
            "SERVO3_TRIM": 1500, "RC_OVERRIDE_TIME": 3.0, "FRAME_CONFIG": 1, "SCR_ENABLE": 0,
            "FS_PILOT_TIMEOUT": 3.0, "FS_PILOT_INPUT": 2, "JS_GAIN_DEFAULT": 0.5,
            "BTN6_FUNCTION": 3, "BTN4_FUNCTION": 4, "BTN1_FUNCTION": 5}
    for name in want:
        read(peer, name)
    got = {}
    while len(got) < len(want):
        msg = await peer.wait_for("PARAM_VALUE")
        got[name_of(msg)] = msg.param_value
    assert got == pytest.approx(want)


async def test_unknown_names_and_indexes_get_no_answer(start_sim: Any) -> None:
    sim, peer = await start_sim(lockstep=True)
    read(peer, "NO_SUCH_PARAM")
    read(peer, index=10_000)
    set_param(peer, "NO_SUCH_PARAM", 1)
    set_param(peer, "MAV_GCS_SYSID", math.nan, INT16)
    read(peer, "RVA_HOLD_MS")  # the script's: absent while the script does not run
    read(peer, "SCR_ENABLE")  # answered: the replies so far were none
    first = await peer.wait_for("PARAM_VALUE")
    assert name_of(first) == "SCR_ENABLE"
    assert sim.ardusub_parts.param_server.counters.unanswered == 5
    assert sim.ardusub.gcs_system_id == 255


async def test_set_is_converted_to_the_parameters_type_and_read_back(start_sim: Any) -> None:
    sim, peer = await start_sim(lockstep=True)
    set_param(peer, "MAV_GCS_SYSID", 1.4, REAL32)  # the request's type is not looked at
    back = await peer.wait_for("PARAM_VALUE")
    assert (name_of(back), back.param_value, back.param_type, back.param_index) == (
        "MAV_GCS_SYSID", 1.0, INT16, 65535)
    set_param(peer, "FRAME_CONFIG", 300, INT8)
    assert (await peer.wait_for("PARAM_VALUE")).param_value == 127.0  # INT8's range
    assert sim.ardusub.gcs_system_id == 1  # at once: not a boot-time parameter


async def test_request_list_streams_every_parameter_in_index_order(start_sim: Any) -> None:
    sim, peer = await start_sim(lockstep=True)
    peer.send(mavlink2.MAVLink_param_request_list_message(1, 1))
    count = sim.ardusub_parts.params.count
    got = [await peer.wait_for("PARAM_VALUE") for _ in range(count)]
    assert [m.param_index for m in got] == list(range(count))
    assert [name_of(m) for m in got] == list(sim.ardusub_parts.params.names)
    assert all(m.param_count == count for m in got)


async def test_requests_for_another_system_are_not_answered(start_sim: Any) -> None:
    sim, peer = await start_sim(lockstep=True)
    read(peer, "MAV_SYSID", target=7)
    read(peer, "MAV_GCS_SYSID", target=0)  # broadcast: ours too
    assert name_of(await peer.wait_for("PARAM_VALUE")) == "MAV_GCS_SYSID"
    assert sim.counters.not_for_us == 1


def _mavutil_fetch(port: int) -> dict[str, float]:
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                      source_component=190, dialect="common")
    try:
        conn.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        assert conn.recv_match(type="HEARTBEAT", blocking=True, timeout=5) is not None
        conn.param_fetch_all()
        values: dict[str, float] = {}
        while True:
            msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=2)
            if msg is None:
                return values
            values[str(msg.param_id)] = msg.param_value
            if len(values) == msg.param_count:
                return values
    finally:
        conn.close()


async def test_pymavlink_fetches_the_whole_list(start_sim: Any) -> None:
    sim, _ = await start_sim(lockstep=True, params={"MAV_GCS_SYSID": 1})
    values = await asyncio.to_thread(_mavutil_fetch, sim.local_address[1])
    assert len(values) == sim.ardusub_parts.params.count
    assert values["MAV_GCS_SYSID"] == 1 and values["SERVO2_FUNCTION"] == 34


async def test_config_then_options_set_the_starting_values(tmp_path: Path) -> None:
    raw = yaml.safe_load(SIM_FILE.read_text())
    raw["vehicle"] = str(REPO / "config" / "bluerov2.yaml")
    raw["autopilot"] = {"params": {"MAV_GCS_SYSID": 1, "SERVO1_FUNCTION": 59,
                                   "RC_OVERRIDE_TIME": 2}}
    path = tmp_path / "sim.yaml"
    path.write_text(yaml.safe_dump(raw))
    config = load_sim_config(path)
    sim = SimAutopilot(config, AutopilotOptions(
        listen="udpin:127.0.0.1:0", override_timeout_s=5.0,
        params={"SERVO1_FUNCTION": 60, "MAV_SYSID": 3}))
    params = sim.ardusub_parts.params
    assert params.get("MAV_GCS_SYSID") == 1  # the config's
    assert params.get("SERVO1_FUNCTION") == 60  # the options win over the config
    assert params.get("RC_OVERRIDE_TIME") == 5.0  # override_timeout_s over the config
    assert sim.system_id == 3  # the link speaks as MAV_SYSID
    with pytest.raises(ValueError, match="unknown parameter 'NOPE'"):
        SimAutopilot(config, AutopilotOptions(listen="udpin:127.0.0.1:0", params={"NOPE": 1}))


def test_bad_autopilot_section_names_the_key(tmp_path: Path) -> None:
    raw = yaml.safe_load(SIM_FILE.read_text())
    raw["vehicle"] = str(REPO / "config" / "bluerov2.yaml")
    for section, key in (({"params": {"NOPE": 1}}, "autopilot.params.NOPE"),
                         ({"params": {"SCR_ENABLE": "yes"}}, "autopilot.params.SCR_ENABLE"),
                         ({"rc_receiver": "maybe"}, "autopilot.rc_receiver"),
                         ({"script": 1}, "autopilot.script"), ({"spare": 1}, "autopilot.spare")):
        raw["autopilot"] = section
        path = tmp_path / "sim.yaml"
        path.write_text(yaml.safe_dump(raw))
        with pytest.raises(SimConfigError) as info:
            load_sim_config(path)
        assert info.value.key == key


def test_cli_param_flag_sets_values_and_bad_names_exit_2(tmp_path: Path) -> None:
    bad = subprocess.run([sys.executable, "-m", "simulator", "--sim-config", str(SIM_FILE),
                          "--listen", "udpin:127.0.0.1:0", "--param", "NOPE=1",
                          "--duration", "1"], cwd=REPO, capture_output=True, text=True,
                         timeout=60)
    assert bad.returncode == 2 and "unknown parameter 'NOPE'" in bad.stderr
    syntax = subprocess.run([sys.executable, "-m", "simulator", "--sim-config", str(SIM_FILE),
                             "--param", "MAV_GCS_SYSID"], cwd=REPO, capture_output=True,
                            text=True, timeout=60)
    assert syntax.returncode == 2 and "NAME=VALUE" in syntax.stderr
    good = subprocess.run([sys.executable, "-m", "simulator", "--sim-config", str(SIM_FILE),
                           "--listen", "udpin:127.0.0.1:0", "--param", "MAV_GCS_SYSID=1",
                           "--param", "SERVO1_FUNCTION=59", "--duration", "0.5"], cwd=REPO,
                          capture_output=True, text=True, timeout=60)
    assert good.returncode == 0, good.stderr
    assert "MAV_GCS_SYSID=1" in good.stderr and "SERVO1..8_FUNCTION=59,34," in good.stderr
    script = subprocess.run([sys.executable, "-m", "simulator", "--sim-config", str(SIM_FILE),
                             "--listen", "udpin:127.0.0.1:0", "--script", "--param",
                             "SCR_ENABLE=1", "--rc-receiver", "neutral", "--duration", "0.5"],
                            cwd=REPO, capture_output=True, text=True, timeout=60)
    assert script.returncode == 0, script.stderr
    assert "script running, RC receiver neutral" in script.stderr


async def test_older_firmware_names_its_id_parameters_differently(
    start_sim: Any, peer_for: Any
) -> None:
    sim, peer = await start_sim(lockstep=True, legacy_id_names=True,
                                params={"SYSID_MYGCS": 1, **PASSTHROUGH})
    read(peer, "MAV_GCS_SYSID")  # absent on this firmware: no answer
    read(peer, "SYSID_MYGCS")
    msg = await peer.wait_for("PARAM_VALUE")
    assert (name_of(msg), msg.param_value) == ("SYSID_MYGCS", 1.0)
    peer_for(sim, 1, 191).send(rc_channels_override(1, 1, {9: 1700}))
    assert (await peer.wait_for("SERVO_OUTPUT_RAW")).servo1_raw == 1700
