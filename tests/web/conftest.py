"""One simulator + daemon + `rovalloc web` + headless chromium, shared by the page's tests.

The stack is `demo.stack.LoopbackStack` (what `rovalloc demo` and the end-to-end tests start);
the page's process is started as a user would (`python -m service.cli.main web`); the browser
is Debian's chromium driven by Playwright (never a downloaded browser). Without chromium or
Playwright every test here is skipped with the reason (`make test` installs chromium).
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from demo.stack import LoopbackStack, StackOptions
from tests.support.brokers import mosquitto_broker
from tests.support.daemon_fixtures import autopilot, start
from tests.support.procs import VEHICLE_FILE, MavPeer
from tests.web.web_helpers import WebStack, start_web, stop_web, web_argv

# the hostile-input and MQTT tests run their own daemon (and broker)
__all__ = ["autopilot", "mosquitto_broker", "start"]

_CHROMIUM = next((p for p in (shutil.which("chromium"), "/usr/bin/chromium")
                  if p and Path(p).exists()), None)


@pytest.fixture(scope="module")
def web_stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[WebStack]:
    if _CHROMIUM is None:
        pytest.skip("no chromium (Debian's chromium package; `make browser` installs it)")
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="playwright not installed (requirements-dev.lock)")
    work = tmp_path_factory.mktemp("web")
    stack = LoopbackStack(StackOptions(vehicle_path=VEHICLE_FILE), work).start()
    web, url = start_web(web_argv(stack.daemon_config_path, stack.gcs_address,
                                  stack.status_path, stack.sim_port), stack.work_dir)
    gcs = MavPeer(system=255, component=190, remote=stack.gcs_address)
    gcs.send(gcs.mav.heartbeat_encode(6, 8, 0, 0, 4))
    try:
        with sync_api.sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=_CHROMIUM, headless=True,
                                         args=["--no-sandbox", "--disable-gpu"])
            context = browser.new_context(viewport={"width": 1400, "height": 900},
                                          accept_downloads=True)
            page = context.new_page()
            page.on("dialog", lambda dialog: dialog.accept())  # the confirmations
            page.goto(url)
            yield WebStack(stack, url, web, gcs, page, work / "screenshots")
            browser.close()
    finally:
        gcs.close()
        stop_web(web)
        stack.stop()
