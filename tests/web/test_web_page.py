"""The vehicle's page in a real browser against `rovalloc sim` + the daemon + `rovalloc web`.

Each test leaves a screenshot of its view in docs/images/ (the README shows them).
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

from pymavlink import mavutil

from tests.e2e.e2e_helpers import arm
from tests.support.procs import manual_control, statustexts
from tests.web.web_helpers import WebStack


def _post(url: str, body: bytes) -> tuple[int, dict[str, Any]]:
    request = urllib.request.Request(url, data=body, method="POST",
                                     headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(request, timeout=10) as reply:
            return reply.status, json.loads(reply.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


def test_live_view_updates_without_reload(web_stack: WebStack) -> None:
    page = web_stack.page
    page.wait_for_function("window.liveUpdates > 5", timeout=10_000)
    start = page.evaluate("window.liveUpdates")
    time.sleep(2.0)
    rate = (page.evaluate("window.liveUpdates") - start) / 2.0
    assert rate >= 10.0, f"{rate:.1f} updates/s"
    assert page.inner_text("#state-preflight") == "passed"
    assert page.inner_text("#state-armed") == "disarmed"
    assert page.locator("#thrusters tr").count() == 1 + 6
    # what BlueOS's helper reads to put the page in its menu
    with urllib.request.urlopen(web_stack.url + "register_service", timeout=5) as reply:
        service = json.loads(reply.read())
    assert service["name"] and service["works_in_relative_paths"] is True
    print(f"live view: {rate:.1f} updates/s")


def test_stick_change_appears_within_one_second(web_stack: WebStack) -> None:
    page, gcs = web_stack.page, web_stack.gcs
    assert page.inner_text("#stick-forward") == "0.00"
    sent_s = time.monotonic()
    seen_s = None
    while time.monotonic() - sent_s < 3.0:
        manual_control(gcs, x=600, r=-300)
        if page.inner_text("#stick-forward") == "0.60":
            seen_s = time.monotonic()
            break
        time.sleep(0.02)
    assert seen_s is not None, "the stick never showed"
    latency_s = seen_s - sent_s
    assert latency_s <= 1.0, f"{latency_s:.3f} s"
    assert page.inner_text("#stick-yaw") == "-0.30"
    print(f"stick change on the page after {latency_s * 1000:.0f} ms")
    manual_control(gcs)  # sticks centred again


def test_parameter_round_trips_and_out_of_range_is_refused(web_stack: WebStack) -> None:
    page = web_stack.page
    web_stack.view("tuning")
    page.wait_for_selector("#p-PILOT_EXPO")
    page.wait_for_function("document.getElementById('p-PILOT_EXPO').value !== ''")
    page.fill("#p-PILOT_EXPO", "0.3")
    page.click("button[data-name=PILOT_EXPO]")
    page.wait_for_function(
        "document.getElementById('ps-PILOT_EXPO').textContent.startsWith('done')")
    assert abs(float(page.inner_text("#ps-PILOT_EXPO").split(":")[1]) - 0.3) < 1e-6
    # the daemon holds it: asked over MAVLink again, it says the same
    web_stack.hello()
    web_stack.gcs.send(web_stack.gcs.mav.param_request_read_encode(1, 191, b"PILOT_EXPO", -1))
    value = web_stack.gcs.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == "PILOT_EXPO")
    assert value is not None and abs(value.param_value - 0.3) < 1e-6
    # out of its range: refused with the reason, nothing sent
    page.fill("#p-PILOT_EXPO", "5")
    page.click("button[data-name=PILOT_EXPO]")
    page.wait_for_function(
        "document.getElementById('ps-PILOT_EXPO').textContent.startsWith('refused')")
    assert "out of range [0, 1], got 5" in page.inner_text("#ps-PILOT_EXPO")
    # in range but refused by the daemon's own cross-check: its reason, its value
    page.fill("#p-THR5_ENABLE", "0")
    page.click("button[data-name=THR5_ENABLE]")
    page.wait_for_function(
        "document.getElementById('ps-THR5_ENABLE').textContent.startsWith('done')")
    page.fill("#p-THR6_ENABLE", "0")
    page.click("button[data-name=THR6_ENABLE]")
    page.wait_for_function(
        "document.getElementById('ps-THR6_ENABLE').textContent.startsWith('refused')")
    refused = page.inner_text("#ps-THR6_ENABLE")
    page.fill("#p-THR5_ENABLE", "1")
    page.click("button[data-name=THR5_ENABLE]")
    page.wait_for_function(
        "document.getElementById('ps-THR5_ENABLE').textContent.startsWith('done')")
    assert "THR6_ENABLE: subsystem vertical would have no thruster" in refused, refused
    page.evaluate("document.getElementById('ps-THR6_ENABLE').scrollIntoView()")
    web_stack.shot("tuning", full_page=False)  # the thruster group and both refusals' words
    # what anyone on the link can make the daemon say is shown as text, never as markup
    web_stack.hello()
    web_stack.gcs.send(web_stack.gcs.mav.param_set_encode(1, 191, b"<i id=pwn>", 1.0, 9))
    web_stack.view("live")
    page.wait_for_function("document.getElementById('texts').textContent.includes('<i id=pwn>')")
    assert page.evaluate("document.getElementById('pwn')") is None
    web_stack.view("tuning")
    # malformed requests: a clear answer
    status, body = _post(web_stack.url + "api/params", b"{not json")
    assert status == 400 and "not JSON" in body["error"]
    status, body = _post(web_stack.url + "api/params", b'{"name": "NOPE", "value": 1}')
    assert status == 422 and "no parameter" in body["error"]


def test_vehicle_view_draws_every_thruster(web_stack: WebStack) -> None:
    page = web_stack.page
    web_stack.view("vehicle")
    assert page.locator("#top circle").count() == 6
    assert page.locator("#side circle").count() == 6
    assert page.locator("#slices svg").count() >= 3
    assert page.locator("#vehicle-table tr").count() == 1 + 6
    web_stack.shot("vehicle")


def test_setup_table_equals_setup_autopilot(web_stack: WebStack) -> None:
    page, stack = web_stack.page, web_stack.stack
    web_stack.view("setup")
    page.click("#setup-refresh")
    page.wait_for_function(
        "document.getElementById('setup-table').textContent.includes('verdict')",
        timeout=30_000)
    shown = page.inner_text("#setup-table")
    cli = subprocess.run(
        [sys.executable, "-m", "service.cli.main", "setup-autopilot", "--config",
         str(stack.daemon_config_path), "--autopilot", f"udpout:127.0.0.1:{stack.sim_port}"],
        capture_output=True, text=True, timeout=60, env=stack._child_env())
    assert shown.strip() == cli.stdout.strip()
    web_stack.shot("setup")


def _servo_outputs(web_stack: WebStack, duration_s: float) -> list[tuple[float, list[int]]]:
    """The thruster outputs of each SERVO_OUTPUT_RAW (forwarded by the daemon), dated on
    arrival."""
    out = []
    deadline = time.monotonic() + duration_s
    while (left := deadline - time.monotonic()) > 0:
        for msg in web_stack.gcs.read_datagram(left):
            if msg.get_type() == "SERVO_OUTPUT_RAW":
                out.append((time.monotonic(),
                            [int(getattr(msg, f"servo{i}_raw")) for i in range(1, 7)]))
    return out


def test_thruster_test_moves_one_thruster_for_at_most_two_seconds(web_stack: WebStack) -> None:
    page = web_stack.page
    web_stack.view("test")
    page.select_option("#test-thruster", "3")
    page.fill("#test-percent", "30")
    page.fill("#test-duration", "5")  # more than the daemon allows: it runs 2 s
    page.dispatch_event("#test-percent", "input")
    assert "should push the vehicle" in page.inner_text("#test-expect")
    web_stack.hello()
    # the outputs are read in a thread: the browser's confirmation is answered only while
    # Playwright is waiting on the page
    samples: list[tuple[float, list[int]]] = []
    reader = threading.Thread(target=lambda: samples.extend(_servo_outputs(web_stack, 3.5)))
    reader.start()
    page.click("#test-run")
    page.wait_for_function("document.getElementById('test-result').textContent !== ''")
    reader.join()
    assert "for 2.0 s" in page.inner_text("#test-result")
    moving = [(t, [i for i, p in enumerate(pwm) if p != 1500]) for t, pwm in samples]
    moved = [t for t, which in moving if which]
    assert {i for _, which in moving for i in which} == {2}, (  # thruster 3 and no other
        len(samples), page.inner_text("#test-result"))
    span_s = moved[-1] - moved[0]
    assert 1.5 <= span_s <= 2.0 + 0.1, f"{span_s:.2f} s"  # one telemetry period of slack
    web_stack.shot("thruster-test")
    # a reversed propeller is fixed from here: MOT3_DIR flipped, confirmed by the daemon, back
    for expected in ("-1", "1"):
        page.click("#test-flip")
        page.wait_for_function("document.getElementById('test-result').textContent"
                               f".includes('MOT3_DIR is now {expected} ')")
    print(f"thruster test: output 3 moved for {span_s:.2f} s")


def test_refused_while_armed_and_the_dive_is_logged(web_stack: WebStack) -> None:
    page, gcs = web_stack.page, web_stack.gcs
    web_stack.hello()
    arm(gcs, True)
    try:
        page.wait_for_function("document.getElementById('state-armed').textContent === 'ARMED'")
        web_stack.view("live")
        for _ in range(30):  # a short dive: forward, 1.5 s
            manual_control(gcs, x=500)
            time.sleep(0.05)
        for _ in range(10):  # then full forward and yaw: some thrusters at their bounds
            manual_control(gcs, x=1000, r=1000)
            time.sleep(0.05)
        page.wait_for_selector("#thrusters tr.sat")
        web_stack.shot("live")
        web_stack.view("test")
        page.fill("#test-duration", "1")
        page.click("#test-run")
        page.wait_for_function(
            "document.getElementById('test-result').textContent.startsWith('refused')")
        assert "armed" in page.inner_text("#test-result")
        # the autopilot set-up is not applied while armed, nor without the confirmation
        status, body = _post(web_stack.url + "api/setup/apply", b'{"confirm": true}')
        assert status == 409 and "armed" in body["error"], body
        status, body = _post(web_stack.url + "api/setup/apply", b"{}")
        assert status == 400 and "confirm" in body["error"], body
    finally:
        arm(gcs, False)
    time.sleep(0.5)  # the recorder writes the dive's end
    web_stack.view("dives")
    page.click("#dives-refresh")
    page.wait_for_selector("a.dive-download")
    page.click("#dives button[data-plot]")
    with page.expect_download() as info:
        page.click("a.dive-download")
    path = info.value.path()
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    assert lines[0].startswith("t_s,mode,stick_forward")
    rows = [line.split(",") for line in lines[1:] if not line.startswith("#")]
    assert len(rows) >= 10
    forward = lines[0].split(",").index("stick_forward")
    assert any(abs(float(r[forward]) - 0.5) < 1e-6 for r in rows)
    # the same dive as a MAVLink telemetry log, which pymavlink (MAVExplorer's reader) opens
    with page.expect_download() as info:
        page.click("a.dive-tlog")
    log = mavutil.mavlink_connection(str(info.value.path()))
    kinds: dict[str, int] = {}
    while (msg := log.recv_match()) is not None:
        kinds[msg.get_type()] = kinds.get(msg.get_type(), 0) + 1
    assert kinds.get("SERVO_OUTPUT_RAW", 0) >= 10 and kinds.get("DEBUG_FLOAT_ARRAY", 0) >= 10
    assert kinds.get("HEARTBEAT", 0) >= 1, kinds
    web_stack.shot("dives")
    assert not any("Thruster test: 3" in t for t in statustexts(gcs.collect(0.1)))
