"""The Sweep tab in a real browser: a 2 x 2 sweep of 1 s runs while the live robot keeps moving.

The page sets the axes (K: 50, 200; K_f: 1e-3, 1e-2), starts the sweep, sees the progress bar
complete and the map drawn, loads a cell into the live simulation and then runs it as the twin.
The live simulation's time must keep advancing while the sweep runs (simulated-time progress, not
a rate). Set MM_LAB_SWEEP_SCREENSHOT=PATH to save the tab with its map.
"""

from __future__ import annotations

import functools
import io
import itertools
import os
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import polling
import pytest
from chromium import launch_chromium, require_chromium
from live_app import shared

from app.sim.scenario import Scenario
from app.ui.server import AppServer, Rates

pytestmark = [pytest.mark.browser, pytest.mark.slow]

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

TIMEOUT = 30.0  # [s] SwiftShader's first interactions can take seconds; the worker process starts in ~2 s
SCREENSHOT = os.environ.get("MM_LAB_SWEEP_SCREENSHOT")
wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.05)


@pytest.fixture(scope="module")
def page() -> Iterator[tuple[AppServer, Any, list[str]]]:
    app = AppServer(
        Scenario(controller="estimated"), port=0, lessons=[], rates=Rates(scene=10.0, plots=2.0, paths=1.0, status=4.0)
    )
    app.start()
    errors: list[str] = []
    with playwright_api.sync_playwright() as pw:
        browser = launch_chromium(pw)
        context = browser.new_context(viewport={"width": 1400, "height": 1000})
        pg = context.new_page()
        pg.on("pageerror", lambda exc: errors.append(f"pageerror: {exc}"))
        try:
            pg.goto(app.urls()[0], timeout=TIMEOUT * 1000)
            wait_for(lambda: app.clients(), what="the page to connect")
            pg.get_by_role("tab", name="Sweep").wait_for(timeout=TIMEOUT * 1000)
            yield app, pg, errors
        finally:
            context.close()
            browser.close()
            app.stop()


def _click(pg: Any, locator: Any) -> None:
    """Click at the centre (viser's panel re-renders: playwright's click can wait for ever)."""
    locator.wait_for(timeout=TIMEOUT * 1000)
    locator.scroll_into_view_if_needed(timeout=TIMEOUT * 1000)
    box = locator.bounding_box()
    pg.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)


def _input(pg: Any, label: str) -> Any:
    """The row of the input labelled `label` (viser's text inputs carry no id for the label's `for`)."""
    lab = pg.locator("label", has_text=label).first
    lab.wait_for(timeout=TIMEOUT * 1000)
    return pg.locator("div").filter(has=lab).filter(has=pg.locator("input")).last


def _fill(pg: Any, label: str, text: str) -> None:
    box = _input(pg, label).locator("input").first
    box.fill(text)
    box.press("Enter")


def _slider_to_min(pg: Any, label: str) -> None:
    thumb = _input(pg, label).locator("[role=slider]")
    thumb.focus()
    thumb.press("Home")


def _choose(pg: Any, label: str, option_text: str) -> None:
    _click(pg, _input(pg, label).locator("input").first)
    _click(pg, pg.get_by_role("option", name=option_text, exact=False).first)


def test_a_small_sweep_draws_a_map_while_the_robot_moves_and_a_cell_loads(page: Any) -> None:
    app, pg, errors = page
    session = shared(app)
    desk = session.commands.sweeps
    _click(pg, pg.get_by_role("tab", name="Sweep"))
    for label, text in (("x from", "50"), ("x to", "200"), ("y from", "1e-3"), ("y to", "1e-2")):
        _fill(pg, label, text)
    for label in ("x points", "y points", "run [s]"):
        _slider_to_min(pg, label)
    wait_for(lambda: "4 runs of 1 s" in pg.locator("body").inner_text(), what="the tab to count 4 runs of 1 s")
    wait_for(lambda: session.runner.snapshot.t > 0.5, what="the live simulation running")

    _click(pg, pg.get_by_role("button", name="Start sweep"))
    wait_for(lambda: desk.running, what="the sweep to start")
    times = []
    while desk.running:  # the live simulation's time while the worker process runs the sweep
        times.append(session.runner.snapshot.t)
        time.sleep(0.1)
        assert len(times) < TIMEOUT * 10, "the sweep did not end"
    assert desk.progress() == (4, 4), desk.message
    assert times[-1] - times[0] > 0.5, (
        f"the live simulation stalled during the sweep: t = {times[0]:.2f} .. {times[-1]:.2f}"
    )
    assert sum(b > a for a, b in itertools.pairwise(times)) >= 0.8 * (len(times) - 1), times
    assert len(desk.cells) == 4 and all("K = " in c.label for c in desk.cells)

    bar = pg.locator(".mantine-Progress-section")
    wait_for(lambda: bar.count() and float(bar.first.get_attribute("aria-valuenow") or 0) >= 99.9, what="100 %")
    image = pg.locator("img[src^='blob:'], img[src^='data:']").first
    wait_for(lambda: image.is_visible(), what="the map in the page")
    pixels = _rgb(image.screenshot(timeout=TIMEOUT * 1000))
    assert pixels.std() > 20 and (pixels[..., 1] > pixels[..., 0] + 40).mean() > 0.02, "no viridis map drawn"
    if SCREENSHOT:
        pg.screenshot(path=SCREENSHOT)

    generation = session.runner.snapshot.generation
    _choose(pg, "cell", "K = 200, K_f = 0.01")
    _click(pg, pg.get_by_role("button", name="Load this cell live"))
    wait_for(
        lambda: np.allclose(session.runner.query(lambda s: (float(s.law.K[0]), float(s.law.Kf[0]))), (200.0, 0.01)),
        what="the cell's K and K_f in the live simulation",
    )
    # restarted at t = 0 with the cell's scenario (the snapshot saying so is published at the next tick)
    wait_for(lambda: session.runner.snapshot.generation > generation, what="the restart's snapshot")

    _choose(pg, "cell", "K = 50, K_f = 0.001")
    _click(pg, pg.get_by_role("button", name="Compare with this cell"))
    wait_for(lambda: session.runner.snapshot.twin is not None, what="the twin")
    twin = session.runner.snapshot.twin
    assert twin is not None and dict(twin.overrides) == {"K": (50.0,), "Kf": (0.001,)}
    twin_sim = session.runner.twin
    assert twin_sim is not None and float(twin_sim.law.K[0]) == 50.0 and float(session.runner.sim.law.K[0]) == 200.0
    wait_for(lambda: "Twin (estimated, K = 50" in pg.locator("body").inner_text(), what="the twin on the status line")
    assert not errors, errors


def _rgb(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
