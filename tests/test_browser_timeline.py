"""The timeline and the keys in a real page (Debian Chromium on SwiftShader, driven by playwright).

Keys pressed in the page reach the run (space pauses: simulated time stops; ← → move along the
timeline; r resets to t ≈ 0); a click on the timeline's track rewinds to that instant and
"Resume from here" branches the run with a lower K_f, the original continuation drawn as the twin
(it swings ~0.2 m off after the flip; the branch's F̂ catches up 10x faster, |e_ee| < 5 cm).

Set MM_LAB_TIMELINE_SCREENSHOT=docs/timeline.png to save the README's screenshot (1600x900).
"""

from __future__ import annotations

import functools
import math
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import polling
import pytest
from chromium import close_notices, launch_chromium, require_chromium
from live_app import panel, shared

from app.sim.scenario import Scenario
from app.ui.panel.panels import set_value
from app.ui.server import AppServer, Rates
from app.ui.view.plots import CHARTS

pytestmark = [pytest.mark.browser, pytest.mark.slow]

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

TIMEOUT = 20.0  # [s] SwiftShader's first interactions can take 4-6 s
SCREENSHOT = os.environ.get("MM_LAB_TIMELINE_SCREENSHOT")
#: The square force flips at t = 4 s: the instant a class wants to see again.
SCENARIO = Scenario(force="square", force_period=8.0)

wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.05)


@pytest.fixture(scope="module")
def app() -> Iterator[tuple[AppServer, Any]]:
    lab = AppServer(SCENARIO, port=0, lessons=[], rates=Rates(scene=15.0, plots=4.0, paths=1.0, status=3.0))
    lab.start()
    with playwright_api.sync_playwright() as pw:
        browser = launch_chromium(pw)
        context = browser.new_context(viewport={"width": 1600, "height": 900})
        page = context.new_page()
        try:
            page.goto(lab.urls()[0], timeout=TIMEOUT * 1000)
            wait_for(lambda: lab.clients(), what="the page to connect")
            page.get_by_role("tab", name="Controller").wait_for(timeout=TIMEOUT * 1000)
            yield lab, page
        finally:
            context.close()
            browser.close()
            lab.stop()


def _click(page: Any, locator: Any, fraction: float = 0.5) -> None:
    """A mouse click at `fraction` of the element's width (viser's panel re-renders: no `.click()`)."""
    locator.wait_for(timeout=TIMEOUT * 1000)
    box = locator.bounding_box()
    page.mouse.click(box["x"] + fraction * box["width"], box["y"] + 0.5 * box["height"])


def _timeline(page: Any) -> Any:
    label = page.locator("label", has_text="timeline").first
    label.wait_for(timeout=TIMEOUT * 1000)
    return page.locator(f'[id="{label.get_attribute("for")}"]')


def test_keys_in_the_page_pause_step_and_reset(app: tuple[AppServer, Any]) -> None:
    lab, page = app
    runner = shared(lab).runner
    wait_for(lambda: runner.snapshot.t > 1.5, what="t > 1.5 s")
    page.mouse.click(800, 880)  # the 3D view: the keys are the page's, not a widget's
    page.keyboard.press(" ")
    wait_for(lambda: runner.snapshot.paused, what="space to pause")
    t_paused = runner.snapshot.t
    time.sleep(0.6)
    assert runner.snapshot.t == t_paused  # simulated time stopped
    timeline = shared(lab).commands.timeline
    span = timeline.span()
    assert span is not None
    newest = span[1]  # the newest row (rows every 10 ms; the run may have paused between two)
    page.keyboard.press("ArrowLeft")
    page.keyboard.press("ArrowLeft")
    wait_for(lambda: timeline.cursor is not None and abs(timeline.cursor - (newest - 0.02)) < 1e-6, what="← ←")
    page.keyboard.press("ArrowRight")
    wait_for(lambda: timeline.cursor is not None and abs(timeline.cursor - (newest - 0.01)) < 1e-6, what="→")
    thumb = _timeline(page).locator("[role=slider]")
    wait_for(lambda: abs(float(thumb.get_attribute("aria-valuenow")) - (newest - 0.01)) < 0.006, what="the slider")
    page.keyboard.press("r")
    wait_for(lambda: runner.snapshot.generation > 0 and not runner.snapshot.paused, what="r to reset and run")
    assert runner.snapshot.t < 0.5 and timeline.cursor is None


def test_rewind_to_the_flip_and_branch_with_another_kf(app: tuple[AppServer, Any]) -> None:
    lab, page = app
    session, seat = shared(lab), panel(lab)
    runner, timeline = session.runner, session.commands.timeline
    wait_for(lambda: runner.snapshot.t > 6.5, timeout=40.0, what="past the flip at 4 s")
    track = _timeline(page)
    _click(page, track, 0.05)  # a click on the track: back to early in the run (pauses)
    wait_for(lambda: timeline.cursor is not None and runner.snapshot.paused, what="the rewind")
    span = timeline.span()
    assert span is not None and timeline.cursor is not None and timeline.cursor < 0.3 * span[1]
    set_value(timeline_slider := seat.timeline.slider, 3.5)  # to just before the flip (as a drag there)
    assert timeline.cursor == pytest.approx(3.5) and timeline_slider.value == 3.5
    set_value(seat.panels.Kf.handle, math.log10(5e-4))  # K_f 10x lower: F̂ follows the flip 10x faster
    _click(page, page.get_by_role("button", name="Resume from here"))
    wait_for(lambda: timeline.ghost is not None and not runner.snapshot.paused, what="the branch")
    assert runner.snapshot.t < 4.0
    wait_for(lambda: runner.snapshot.t > 6.0, timeout=40.0, what="2 s past the flip in the branch")
    page.mouse.click(800, 880)
    page.keyboard.press(" ")
    wait_for(lambda: runner.snapshot.paused, what="paused")
    charts = page.locator(".uplot")
    wait_for(lambda: charts.count() == len(CHARTS) + 1, what="the chart of this run against the original")
    twin = session.scene.twin
    assert twin is not None and twin.visible
    wait_for(lambda: "branched at t = 3.50 s" in page.locator("body").inner_text(), what="the readout")
    if SCREENSHOT:  # back to 1.2 s after the flip, where the original is furthest off
        set_value(seat.timeline.slider, 5.2)
        close_notices(page)
        time.sleep(2.0)
        Path(SCREENSHOT).parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=SCREENSHOT)
