"""`mm-lab serve --replay FILE.csv` in a real page (Debian Chromium on SwiftShader, driven by playwright).

The page opens paused on the recording, says it is a read-only replay, and the robot drawn in the
3D view moves when the timeline is clicked and when the replay plays; the charts end at the
playhead in the page. Set MM_LAB_REPLAY_SCREENSHOT=FILE.png to save a screenshot of the replay.
"""

from __future__ import annotations

import functools
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import polling
import pytest
from chromium import launch_chromium, platform_centroid, require_chromium
from live_app import panel, shared

from app.cli import main
from app.sim.recording_io import read_recording
from app.ui.panel.panels import set_value
from app.ui.server import AppServer, Rates

pytestmark = [pytest.mark.browser, pytest.mark.slow]

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

TIMEOUT = 20.0  # [s] SwiftShader's first interactions can take 4-6 s
SCREENSHOT = os.environ.get("MM_LAB_REPLAY_SCREENSHOT")
wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.05)
#: The newest x of every chart in the page (uPlot's data, via viser's test hooks).
CHART_ENDS_JS = """() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(tp => {
  const x = tp.chart.data[0]; return x && x.length ? x[x.length - 1] : null; })"""


@pytest.fixture(scope="module")
def app(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[AppServer, Any]]:
    csv = tmp_path_factory.mktemp("replay") / "run.csv"
    argv = ["run", "--duration", "4", "--force", "square", "--force-period", "2", "--out", str(csv), "--quiet"]
    assert main(argv) == 0
    rates = Rates(scene=15.0, plots=4.0, paths=1.0, status=3.0)
    server = AppServer(port=0, lessons=[], rates=rates, replay=read_recording(csv)).start()
    with playwright_api.sync_playwright() as pw:
        browser = launch_chromium(pw)
        context = browser.new_context(viewport={"width": 1600, "height": 900})
        page = context.new_page()
        try:
            page.goto(server.urls()[0], timeout=TIMEOUT * 1000)
            wait_for(lambda: server.clients(), what="the page to connect")
            yield server, page
        finally:
            context.close()
            browser.close()
            server.stop()


def _chart_ends(page: Any) -> list[float]:
    return [float(v) for v in page.evaluate(CHART_ENDS_JS) if v is not None]


def test_the_replay_page_moves_the_robot_when_scrubbed_and_played(app: tuple[AppServer, Any]) -> None:
    server, page = app
    session, seat = shared(server), panel(server)
    body = page.locator("body")
    wait_for(lambda: "Replay paused" in body.inner_text() and "read only" in body.inner_text(), what="the banner")
    page.get_by_role("button", name="Run this scenario live").wait_for(timeout=TIMEOUT * 1000)
    set_value(seat.panels.follow, False)  # a still camera: what moves on the canvas is the robot
    time.sleep(1.5)
    start = platform_centroid(page, TIMEOUT, least=0.001)
    label = page.locator("label", has_text="timeline").first
    track = page.locator(f'[id="{label.get_attribute("for")}"]')
    box = track.bounding_box()
    page.mouse.click(box["x"] + 0.9 * box["width"], box["y"] + 0.5 * box["height"])  # a click on the track
    wait_for(lambda: session.runner.snapshot.t > 3.0, what="the playhead near the end")
    t_shown = session.runner.snapshot.t
    wait_for(lambda: any(abs(x - t_shown) < 0.02 for x in _chart_ends(page)), what="the charts to end there")
    wait_for(
        lambda: np.linalg.norm(platform_centroid(page, TIMEOUT, least=0.001) - start) > 40.0,
        what="the robot drawn elsewhere",
    )
    scrubbed = platform_centroid(page, TIMEOUT, least=0.001)
    # Back near the start, then play: the robot moves on its own, the charts follow the playhead.
    page.mouse.click(box["x"] + 0.05 * box["width"], box["y"] + 0.5 * box["height"])
    wait_for(lambda: session.runner.snapshot.t < 0.6, what="back near the start")
    wait_for(
        lambda: np.linalg.norm(platform_centroid(page, TIMEOUT, least=0.001) - scrubbed) > 40.0,
        what="the robot drawn back",
    )
    near_start = platform_centroid(page, TIMEOUT, least=0.001)
    page.mouse.click(800, 880)  # the 3D view: the keys are the page's
    page.keyboard.press(" ")
    wait_for(lambda: "Replaying" in body.inner_text(), what="the replay to play")
    wait_for(lambda: max(_chart_ends(page), default=0.0) > 2.0, what="the charts to follow the replay")
    wait_for(
        lambda: np.linalg.norm(platform_centroid(page, TIMEOUT, least=0.001) - near_start) > 40.0,
        what="the robot to move on its own",
    )
    wait_for(lambda: "End of the recording" in body.inner_text(), what="the end of the file")
    if SCREENSHOT:
        set_value(seat.timeline.slider, 2.4)
        set_value(seat.panels.follow, True)
        time.sleep(2.5)
        Path(SCREENSHOT).parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=SCREENSHOT)
    assert session.runner.sim.step_count == 0  # nothing was simulated
