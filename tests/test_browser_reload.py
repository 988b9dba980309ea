"""A lab student reloads the page in a real browser and gets their own run back (app.ui.page.seat_token).

Debian Chromium on SwiftShader, driven by playwright; one page, reloaded once. Set
MM_LAB_SCREENSHOT_DIR to keep the screenshot (reload.png).
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import polling
import pytest
from chromium import close_notices, input_for, launch_chromium, require_chromium, sim_time
from live_app import lab_mode

from app.sim.scenario import Scenario
from app.ui.server import AppServer, Rates

pytestmark = pytest.mark.browser

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

VIEWPORT = {"width": 1280, "height": 720}
TIMEOUT = 30.0  # [s]
RATES = Rates(scene=10.0, camera=5.0, plots=3.0, paths=1.0, status=3.0)
wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.05)


def test_a_lab_student_reloads_and_gets_their_run_back(tmp_path: Path) -> None:
    lab = AppServer(Scenario(), port=0, lessons=[], mode="lab", rates=RATES).start()
    mode = lab_mode(lab)
    errors: list[str] = []
    with playwright_api.sync_playwright() as pw:
        browser = launch_chromium(pw)
        context = browser.new_context(viewport=VIEWPORT)
        page = context.new_page()
        page.on("pageerror", lambda exc: errors.append(f"pageerror: {exc}"))
        try:
            page.goto(lab.urls()[0], timeout=TIMEOUT * 1000)
            page.get_by_text("Your own simulation").wait_for(timeout=TIMEOUT * 1000)
            wait_for(lambda: len(mode._tokens) == 1, what="the page's seat token")  # its script reported in
            session = next(iter(mode.by_client.values()))
            name = input_for(page, "your name", TIMEOUT)
            name.fill("Ada", timeout=TIMEOUT * 1000)
            name.press("Enter", timeout=TIMEOUT * 1000)
            wait_for(lambda: mode.roll.connected()[0].name == "Ada", what="the name in the class roll")
            number = mode.roll.connected()[0].number
            page.get_by_role("tab", name="Force").click(timeout=TIMEOUT * 1000)
            thumb = input_for(page, "F_x [N]", TIMEOUT).locator("[role=slider]")
            thumb.focus(timeout=TIMEOUT * 1000)
            for _ in range(3):
                thumb.press("ArrowRight", timeout=TIMEOUT * 1000)
            wait_for(lambda: session.commands.scenario.force_x > Scenario().force_x, what="F_x raised")
            page.get_by_role("tab", name="Run").click(timeout=TIMEOUT * 1000)
            wait_for(lambda: sim_time(page, TIMEOUT) > 1.0, what="the clock running")
            page.get_by_role("button", name="Pause").click(timeout=TIMEOUT * 1000)
            wait_for(lambda: session.runner.paused, what="the run paused")
            t_paused, force_x = session.runner.snapshot.t, session.commands.scenario.force_x

            page.reload(timeout=TIMEOUT * 1000)
            wait_for(
                lambda: any(s.runner is session.runner for s in list(mode.by_client.values())),
                what="the reloaded page's seat taking the run back",
            )
            page.get_by_text("welcome back").first.wait_for(timeout=TIMEOUT * 1000)
            wait_for(lambda: abs(sim_time(page, TIMEOUT) - t_paused) < 0.02, what="its paused clock shown (not t = 0)")
            assert input_for(page, "your name", TIMEOUT).input_value(timeout=TIMEOUT * 1000) == "Ada"
            mine = next(s for s in mode.by_client.values() if s.runner is session.runner)
            assert mine.commands.scenario.force_x == force_x and len(mode.by_client) == 1
            (record,) = mode.roll.connected()
            assert (record.number, record.name) == (number, "Ada")  # the class view's same student
            page.get_by_role("tab", name="Force").click(timeout=TIMEOUT * 1000)
            thumb = input_for(page, "F_x [N]", TIMEOUT).locator("[role=slider]")
            wait_for(lambda: float(thumb.get_attribute("aria-valuenow") or 0) == force_x, what="its F_x shown")
            page.get_by_role("tab", name="Run").click(timeout=TIMEOUT * 1000)
            close_notices(page)
            wait_for(lambda: page.locator(".mantine-Notification-root").count() == 0, what="the notices closed")
            shots = Path(os.environ.get("MM_LAB_SCREENSHOT_DIR") or tmp_path)
            shots.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(shots / "reload.png"))
            assert not errors, errors
        finally:
            context.close()
            browser.close()
            lab.stop()
