"""Small screens in a real page (#11 B3): at 1024 x 768 no panel covers the robot; on a 390 x 844 phone
the charts are one tap away (viser's bottom sheet has a Plots section).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import polling
import pytest
from chromium import close_notices, launch_chromium, project_to_page, require_chromium
from live_app import shared

from app.sim.recorder import COLUMN_INDEX as C
from app.sim.scenario import Scenario
from app.ui.page.layout import PLOTS_NARROW
from app.ui.server import AppServer, Rates

pytestmark = [pytest.mark.browser, pytest.mark.slow]

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

TIMEOUT = 20.0
wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.05)
_TOP_IS_CANVAS = """([x, y]) => { const e = document.elementFromPoint(x, y); return !!e && e.tagName === 'CANVAS'; }"""


@pytest.fixture(scope="module")
def lab() -> Iterator[AppServer]:
    server = AppServer(Scenario(), port=0, lessons=[], rates=Rates(scene=15.0, plots=4.0, paths=1.0, status=3.0))
    server.start()
    try:
        yield server
    finally:
        server.stop()


def _open(pw: Any, lab: AppServer, width: int, height: int) -> tuple[Any, Any]:
    browser = launch_chromium(pw)
    page = browser.new_context(viewport={"width": width, "height": height}).new_page()
    page.goto(lab.urls()[0], timeout=TIMEOUT * 1000)
    page.get_by_role("tab", name="Controller").wait_for(timeout=TIMEOUT * 1000)
    close_notices(page)
    return browser, page


def test_at_1024x768_no_panel_covers_the_robot(lab: AppServer) -> None:
    session = shared(lab)
    with playwright_api.sync_playwright() as pw:
        browser, page = _open(pw, lab, 1024, 768)
        try:
            chart = page.locator(".uplot").first
            wait_for(lambda: chart.bounding_box()["width"] < PLOTS_NARROW, what="the narrower Plots panel")
            client = next(iter(lab.clients().values()))
            seen: list[str] = []

            def robot_in_view() -> bool:
                """Both points on the 3D view now (a loaded page's follow camera may lag the robot a while)."""
                row = session.runner.snapshot.row
                seen.clear()
                for name, p in (
                    ("platform", (row[C["x_p"]], row[C["y_p"]], 0.1)),
                    ("end-effector", (row[C["x_ee"]], row[C["y_ee"]], 0.3)),
                ):
                    x, y = project_to_page(page, client.camera, np.array(p))
                    if not (0 < x < 1024 and 0 < y < 768 and page.evaluate(_TOP_IS_CANVAS, [x, y])):
                        seen.append(f"the {name} at ({x:.0f}, {y:.0f})")
                return not seen

            time.sleep(3.0)  # the follow camera settles on the narrower panels
            try:
                wait_for(robot_in_view, what="the robot clear of every panel")
            except AssertionError:
                pytest.fail(f"a panel covers the robot for {TIMEOUT:.0f} s: {', '.join(seen)}")
        finally:
            browser.close()


def test_on_a_phone_the_charts_are_one_tap_away(lab: AppServer) -> None:
    with playwright_api.sync_playwright() as pw:
        browser, page = _open(pw, lab, 390, 844)
        try:
            section = page.get_by_text("Plots", exact=True)
            wait_for(lambda: section.count() == 1, what="the Plots section of the bottom sheet")
            section.scroll_into_view_if_needed()
            section.click()
            charts = page.locator(".uplot")
            wait_for(lambda: any(charts.nth(i).is_visible() for i in range(charts.count())), what="a chart shown")
        finally:
            browser.close()
