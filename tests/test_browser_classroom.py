"""The classroom modes in a real browser (Debian Chromium on SwiftShader, driven by playwright).

Two small scenes: lab mode with two students (two browser contexts, two simulations) and a locked
viewer in presenter mode who downloads the run as CSV, then unlocks with the passcode. Kept short:
SwiftShader on 2 cores is slow.

Set MM_LAB_SCREENSHOT_DIR=docs to save the screenshots (lab.png, viewer.png) on the way.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import polling
import pytest
from chromium import close_notices, input_for, launch_chromium, require_chromium, sim_time
from live_app import lab_mode, shared

from app.sim.recorder import COLUMNS, read_csv
from app.sim.scenario import Scenario
from app.ui.server import AppServer, Rates

pytestmark = pytest.mark.browser

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

VIEWPORT = {"width": 1280, "height": 720}
TIMEOUT = 30.0  # [s]
RATES = Rates(scene=10.0, camera=5.0, plots=3.0, paths=1.0, status=3.0)
SHOTS = os.environ.get("MM_LAB_SCREENSHOT_DIR")


wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.05)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with playwright_api.sync_playwright() as pw:
        browser = launch_chromium(pw)
        try:
            yield browser
        finally:
            browser.close()


def open_page(browser: Any, url: str, errors: list[str]) -> tuple[Any, Any]:
    context = browser.new_context(viewport=VIEWPORT, accept_downloads=True)
    page = context.new_page()
    page.on("pageerror", lambda exc: errors.append(f"pageerror: {exc}"))
    page.goto(url, timeout=TIMEOUT * 1000)
    return context, page


def shot(page: Any, name: str, tmp: Path) -> Path:
    close_notices(page)  # every one (lab mode shows two: WebGL's and the teacher notice)
    path = Path(SHOTS or tmp) / name
    path.parent.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(path))
    return path


def test_lab_mode_two_students_two_simulations(browser: Any, tmp_path: Path) -> None:
    lab = AppServer(Scenario(), port=0, lessons=[], mode="lab", rates=RATES).start()
    errors: list[str] = []
    contexts = []
    try:
        pages = []
        for _ in range(2):
            context, page = open_page(browser, lab.urls()[0], errors)
            contexts.append(context)
            pages.append(page)
        wait_for(lambda: len(lab_mode(lab).by_client) == 2, what="two sessions")
        for page in pages:
            page.get_by_text("Your own simulation").wait_for(timeout=TIMEOUT * 1000)
            wait_for(lambda: sim_time(page, TIMEOUT) > 1.0, what="each page's clock running")  # noqa: B023 (called at once)
        # student 1 pauses: only their clock stops
        pages[0].get_by_role("button", name="Pause").click(timeout=TIMEOUT * 1000)
        wait_for(lambda: sum(s.runner.paused for s in lab_mode(lab).by_client.values()) == 1, what="one session paused")
        t0, t1 = sim_time(pages[0]), sim_time(pages[1])
        wait_for(lambda: sim_time(pages[1]) > t1 + 1.0, what="student 2's clock going on")  # simulated time
        assert sim_time(pages[0]) == pytest.approx(t0, abs=0.05)
        pages[0].get_by_role("button", name="Play").click(timeout=TIMEOUT * 1000)
        wait_for(lambda: sim_time(pages[0]) > t0 + 2.0, what="student 1 running again")
        path = shot(pages[1], "lab.png", tmp_path)
        assert path.stat().st_size > 50_000
        assert not errors, errors
    finally:
        for context in contexts:
            context.close()
        lab.stop()


def test_presenter_viewer_is_locked_downloads_and_unlocks(browser: Any, tmp_path: Path) -> None:
    lab = AppServer(Scenario(), port=0, lessons=[], mode="presenter", passcode="2718", rates=RATES).start()
    errors: list[str] = []
    context, page = open_page(browser, lab.urls()[0], errors)
    try:
        page.get_by_text("Watching the teacher").wait_for(timeout=TIMEOUT * 1000)
        wait_for(lambda: sim_time(page, TIMEOUT) > 2.0, what="the shared clock running")
        page.get_by_role("tab", name="Force").click(timeout=TIMEOUT * 1000)
        slider = input_for(page, "F_x [N]", TIMEOUT)
        wait_for(lambda: slider.locator("[data-disabled]").count() > 0, what="F_x shown disabled")
        page.get_by_role("tab", name="Run").click(timeout=TIMEOUT * 1000)
        assert page.get_by_role("button", name="Pause").is_disabled()
        path = shot(page, "viewer.png", tmp_path)
        assert path.stat().st_size > 50_000
        # viewers download the run
        with page.expect_download(timeout=TIMEOUT * 1000) as download:
            page.get_by_role("button", name="Download CSV").click(timeout=TIMEOUT * 1000)
        csv = tmp_path / download.value.suggested_filename
        download.value.save_as(csv)
        rec = read_csv(csv)
        assert rec.data.shape[1] == len(COLUMNS) and rec.scenario["controller"] == "adaptive"
        # the teacher types the passcode in the same kind of page
        page.get_by_text("Teacher: unlock the controls").click(timeout=TIMEOUT * 1000)
        passcode = page.get_by_label("passcode", exact=True)  # its label names it (app.ui.page.page links them)
        passcode.fill("2718", timeout=TIMEOUT * 1000)
        page.get_by_role("button", name="Unlock").click(timeout=TIMEOUT * 1000)
        wait_for(lambda: page.get_by_role("button", name="Pause").is_enabled(), what="the controls to unlock")
        page.get_by_text("You have the controls.", exact=False).first.wait_for(timeout=TIMEOUT * 1000)
        assert "2718" not in page.locator("body").inner_text()
        page.get_by_role("button", name="Pause").click(timeout=TIMEOUT * 1000)
        wait_for(lambda: shared(lab).runner.paused, what="the shared simulation paused by the teacher")
        assert not errors, errors
    finally:
        context.close()
        lab.stop()
