"""A student's controller file in a real browser: its name in the Controller tab, its errors on the status line.

Debian Chromium on SwiftShader driven by playwright, against an in-process AppServer started as
`mm-lab serve --controller ctrl.py` starts it. The server side of reloading is tested without a
browser in tests/test_live_controller.py; this checks what the page shows.
"""

from __future__ import annotations

import functools
from pathlib import Path

import polling
import pytest
from chromium import launch_chromium, require_chromium
from live_app import shared

from app.sim import controller_files as student
from app.sim.scenario import Scenario
from app.ui.server import AppServer, Rates

pytestmark = [pytest.mark.browser, pytest.mark.slow]

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

ROOT = Path(__file__).resolve().parents[1]
THEOREM_2 = (ROOT / "lessons" / "exercises" / "solutions" / "05_force_estimation.py").read_text()
TIMEOUT = 30.0  # [s] SwiftShader's first interactions can take 4-6 s
wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.1)


def test_the_page_offers_the_file_by_name_and_shows_its_error(tmp_path: Path) -> None:
    path = tmp_path / "ctrl.py"
    path.write_text(THEOREM_2.replace("my force estimator (Theorem 2)", "Ada's estimator"))
    student.trust(path)
    app = AppServer(
        Scenario(controller=str(path)), port=0, lessons=[], rates=Rates(scene=10.0, plots=2.0, status=3.0)
    ).start()
    errors: list[str] = []
    with playwright_api.sync_playwright() as pw:
        browser = launch_chromium(pw)
        context = browser.new_context(viewport={"width": 1280, "height": 720})
        page = context.new_page()
        page.on("pageerror", lambda exc: errors.append(f"pageerror: {exc}"))
        try:
            page.goto(app.urls()[0], timeout=TIMEOUT * 1000)
            tab = page.get_by_role("tab", name="Controller")
            tab.wait_for(timeout=TIMEOUT * 1000)
            wait_for(lambda: shared(app).runner.snapshot.t > 0.5, what="the file's run going")
            box = tab.bounding_box()  # viser's tabs re-render: click at the centre, not with .click()
            assert box is not None
            page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
            label = page.locator("label", has_text="controller").first
            label.wait_for(timeout=TIMEOUT * 1000)
            select = page.locator(f'[id="{label.get_attribute("for")}"]')
            wait_for(lambda: select.input_value() == "Ada's estimator (ctrl.py)", what="the file's name selected")
            select.click()
            options = page.get_by_role("option")
            wait_for(lambda: "adaptive" in options.all_inner_texts(), what="the dropdown open")
            assert {"none", "measured", "estimated", "adaptive", "Ada's estimator (ctrl.py)"} <= set(
                options.all_inner_texts()
            )
            page.keyboard.press("Escape")

            lines = THEOREM_2.splitlines()
            broken = next(i for i, text in enumerate(lines, 1) if text.startswith("def control"))
            path.write_text(THEOREM_2.replace("def control(obs):", "def control(obs)"))
            body = page.locator("body")
            wait_for(lambda: f"ctrl.py:{broken}: syntax error" in body.inner_text(), what="the error on the page")
            text = body.inner_text()
            assert "Paused" in text and "Fix the file and save it" in text
            assert shared(app).runner.snapshot.stop is not None
            assert not errors, errors
        finally:
            context.close()
            browser.close()
            app.stop()
