"""Presentation mode and the help overlay in a real page at 1280x720 with 150 % zoom (#11 B1, B2).

The page is 853 x 480 CSS px at device scale 1.5, what a projector at 1280 x 720 shows with the
browser zoomed to 150 %. `?` opens the key map and Esc closes it; `p` minimizes the control panel
and the Plots panel for this browser, shows two large charts fed with the run's data and keeps the
robot in view beside them; at most 3 charts; `p` again puts the page back.

Set MM_LAB_PRESENTATION_SCREENSHOT=docs/presentation.png to save the README's screenshot.
"""

from __future__ import annotations

import functools
import os
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import polling
import pytest
from chromium import app_page, project_to_page, require_chromium
from live_app import shared

from app.sim.recorder import COLUMN_INDEX as C
from app.sim.scenario import Scenario
from app.ui.page.presentation import DEFAULT_CHARTS, MAX_CHARTS
from app.ui.panel.panels import set_value
from app.ui.server import AppServer, Rates

pytestmark = [pytest.mark.browser, pytest.mark.slow]

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

TIMEOUT = 20.0
SCREENSHOT = os.environ.get("MM_LAB_PRESENTATION_SCREENSHOT")
#: 1280 x 720 at 150 % zoom.
VIEWPORT, SCALE = {"width": 853, "height": 480}, 1.5

wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.05)


@pytest.fixture(scope="module")
def app() -> Iterator[tuple[AppServer, Any]]:
    lab = AppServer(Scenario(), port=0, lessons=[], rates=Rates(scene=15.0, plots=4.0, paths=1.0, status=3.0))
    lab.start()
    try:
        with app_page(lab, VIEWPORT, TIMEOUT, scale=SCALE, close_notice=True) as (page, _errors):
            yield lab, page
    finally:
        lab.stop()


_CANVAS_AT = """([x, y]) => { const e = document.elementFromPoint(x, y); return !!e && e.tagName === 'CANVAS'; }"""


def _press(page: Any, key: str) -> None:
    """Click the 3D view where no panel covers it (the keys are the page's, not a widget's), then press."""
    w, h = VIEWPORT["width"], VIEWPORT["height"]
    spot = next((x, y) for y in (h - 30, h // 2) for x in range(20, w, 20) if page.evaluate(_CANVAS_AT, [x, y]))
    page.mouse.click(*spot)
    page.keyboard.press(key)


def test_question_mark_opens_the_key_map_and_escape_closes_it(app: tuple[AppServer, Any]) -> None:
    _lab, page = app
    _press(page, "?")
    dialog = page.get_by_role("dialog")
    wait_for(lambda: dialog.count() == 1 and "presentation mode" in dialog.inner_text(), what="the key map")
    page.keyboard.press("Escape")
    wait_for(lambda: page.get_by_role("dialog").count() == 0, what="Esc to close it")


def test_p_presents_large_charts_beside_the_robot_and_p_again_restores(app: tuple[AppServer, Any]) -> None:
    lab, page = app
    session = shared(lab)
    client = next(iter(lab.clients().values()))
    wait_for(lambda: session.runner.snapshot.t > 2.0, what="2 s of the run")
    _press(page, "p")
    wait_for(lambda: client.client_id in session.presentations, what="presentation mode on the server")
    (presentation,) = session.presentations.active()
    assert presentation.page_height == VIEWPORT["height"]  # the page reported its size in CSS px
    assert presentation.shown == DEFAULT_CHARTS
    force = presentation.charts[DEFAULT_CHARTS[0]]
    wait_for(lambda: len(force.data[0]) > 10, what="the force chart fed with the run")
    t = np.asarray(force.data[0])
    assert t[-1] == pytest.approx(session.runner.snapshot.t, abs=1.0)
    leave = page.get_by_role("button", name="Leave presentation (p)")
    wait_for(lambda: leave.is_visible(), what="the presentation panel")
    wait_for(lambda: not page.get_by_role("button", name="Pause").is_visible(), what="the control panel minimized")
    titles = page.locator(".u-title")
    wait_for(lambda: sum(1 for i in range(titles.count()) if titles.nth(i).is_visible()) == 2, what="2 charts shown")
    panel_right = max(b["x"] + b["width"] for b in (leave.bounding_box(),) if b)
    box = leave.bounding_box()
    assert box is not None and box["y"] >= 0 and box["y"] + box["height"] <= VIEWPORT["height"], box  # not cut off
    time.sleep(2.0)  # the follow camera settles on the wider 3D view
    row = session.runner.snapshot.row
    base = project_to_page(page, client.camera, np.array([row[C["x_p"]], row[C["y_p"]], 0.1]))
    assert panel_right < base[0] < VIEWPORT["width"] and 0 < base[1] < VIEWPORT["height"], (base, panel_right)
    if SCREENSHOT:
        page.screenshot(path=SCREENSHOT)
    # a third chart is fine, a fourth is refused and its box put back
    others = [i for i in range(len(presentation.choices)) if i not in DEFAULT_CHARTS]
    set_value(presentation.choices[others[0]], True)
    assert len(presentation.shown) == MAX_CHARTS
    set_value(presentation.choices[others[1]], True)
    assert len(presentation.shown) == MAX_CHARTS and not presentation.choices[others[1]].value
    assert presentation.notice.visible
    _press(page, "p")
    wait_for(lambda: client.client_id not in session.presentations, what="presentation mode off")
    wait_for(lambda: page.get_by_role("button", name="Pause").is_visible(), what="the control panel back")
    assert not page.get_by_role("button", name="Leave presentation (p)").count()
    # the panel rebuilt: the page script's channel box hidden again, every chart as wide as its box
    wait_for(lambda: not page.get_by_label("page", exact=True).is_visible(), what="the channel box hidden")
    wait_for(lambda: not page.evaluate(_STALE_CHARTS), what="every chart fitted to its box")


#: Charts whose width differs from their box's by more than 8 px (stale after a panel was rebuilt).
_STALE_CHARTS = """() => [...document.querySelectorAll('.uplot-container')].filter(b => {
  const u = b.querySelector('.uplot');
  return u && b.clientWidth && Math.abs(b.clientWidth - u.getBoundingClientRect().width) > 8;
}).length"""


_FOCUSED = """() => {
  const e = document.activeElement;
  if (!e) return "";
  const label = e.getAttribute("aria-label") || (e.labels && e.labels[0] && e.labels[0].innerText) || "";
  return (e.getAttribute("role") || e.tagName) + ":" + (label || e.innerText || "").trim();
}"""


def test_every_run_control_is_reachable_with_tab(app: tuple[AppServer, Any]) -> None:
    """B6: the Run tab's controls take the focus in turn with Tab (a keyboard-only user reaches them)."""
    _lab, page = app
    page.get_by_role("tab", name="Run").click()
    page.get_by_role("button", name="Reset").focus()
    seen = []
    for _ in range(40):
        page.keyboard.press("Tab")
        seen.append(page.evaluate(_FOCUSED))
    text = " | ".join(seen)
    for control in (
        "timeline",
        "speed",
        "trajectory",
        "follow robot",
        "paths & trails",
        "Presentation mode (p)",
        "Keyboard shortcuts (?)",
        "Download CSV",
    ):
        assert control in text, f"{control!r} not reached by Tab: {text}"
