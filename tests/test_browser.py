"""The live app in a real browser (Debian Chromium on SwiftShader, driven by playwright).

One server and one page for the whole module (SwiftShader on 2 cores is slow): the page connects
and renders, the plots get data, the K_f slider and the force dropdown reach the running
simulation, and dragging the end-effector handle applies a force that F̂ follows.

Set MM_LAB_SCREENSHOT=docs/screenshot.png to save the README's screenshot (1600x900) on the way.
"""

from __future__ import annotations

import functools
import io
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import polling
import pytest
from chromium import app_page, close_notices, project_to_page, require_chromium
from live_app import panel, shared

from app.sim.recorder import COLUMN_INDEX as C
from app.sim.scenario import Scenario
from app.ui.panel.panels import COMPARE_OFF
from app.ui.server import AppServer, Rates
from app.ui.view import palette
from app.ui.view.plots import CHARTS

#: viser 1.1.1's scene-node drag calls preventDefault in a passive pointer listener: Chromium logs
#: this console error on every grab (harmless: the drag and the locked camera work).
DRAG_NOTE = "Unable to preventDefault inside passive event listener"

pytestmark = pytest.mark.browser

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

VIEWPORT = {"width": 1280, "height": 720}
TIMEOUT = 20.0  # [s] SwiftShader's first interactions can take 4-6 s
SCREENSHOT = os.environ.get("MM_LAB_SCREENSHOT")


wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.05)


class App:
    """The server, the page and the one browser client."""

    def __init__(self, lab: AppServer, page: Any, errors: list[str]) -> None:
        self.lab, self.page, self.errors = lab, page, errors

    @property
    def client(self) -> Any:
        return next(iter(self.lab.clients().values()))

    def row(self, *names: str) -> np.ndarray:
        return shared(self.lab).runner.snapshot.row[[C[n] for n in names]]

    def tab(self, name: str) -> None:
        self.page.get_by_role("tab", name=name).click(timeout=TIMEOUT * 1000)

    def input_for(self, label_prefix: str) -> Any:
        """The input a viser label points at (`<label for=uuid>`)."""
        label = self.page.locator("label", has_text=label_prefix).first
        label.wait_for(timeout=TIMEOUT * 1000)
        return self.page.locator(f'[id="{label.get_attribute("for")}"]')

    def project(self, p_world: np.ndarray) -> np.ndarray:
        """World point -> page CSS pixels through the client's camera."""
        return project_to_page(self.page, self.client.camera, p_world)


@pytest.fixture(scope="module")
def app() -> Iterator[App]:
    lab = AppServer(Scenario(), port=0, lessons=[], rates=Rates(scene=15.0, plots=4.0, paths=1.0, status=3.0))
    lab.start()
    try:
        with app_page(lab, VIEWPORT, TIMEOUT) as (page, errors):
            yield App(lab, page, errors)
    finally:
        lab.stop()


def _image(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)


def test_page_connects_and_canvas_renders(app: App) -> None:
    wait_for(lambda: shared(app.lab).runner.snapshot.t > 1.0, what="the robot moving (t > 1 s)")
    wait_for(lambda: shared(app.lab).frames > 10, what="scene frames")
    close_notices(app.page)
    img = _image(app.page.locator("canvas").first.screenshot(timeout=TIMEOUT * 1000))
    assert img.std() > 10.0, "the 3D canvas is blank"
    blue = (img[..., 2] > img[..., 0] + 60) & (img[..., 2] > 120)  # the platform's blue
    assert blue.mean() > 0.002, "no robot on the canvas"
    if SCREENSHOT:
        wait_for(lambda: shared(app.lab).runner.snapshot.t > 10.0, timeout=30.0, what="10 s of history")
        app.page.set_viewport_size({"width": 1600, "height": 900})
        time.sleep(2.0)
        Path(SCREENSHOT).parent.mkdir(parents=True, exist_ok=True)
        app.page.screenshot(path=SCREENSHOT)
        app.page.set_viewport_size(VIEWPORT)


def test_plots_receive_data(app: App) -> None:
    wait_for(lambda: shared(app.lab).plots.updates > 3, what="plot updates")
    charts = app.page.locator(".uplot")
    wait_for(lambda: charts.count() == len(CHARTS), what="every live chart")
    data = shared(app.lab).plots.handles[0].data
    assert len(data[0]) > 20 and data[0][-1] > 1.0
    scales = shared(app.lab).plots.handles[0].scales
    assert scales is not None and scales["x"]["time"] is False  # simulation seconds, not clock time
    assert "F̂_x" in charts.first.inner_text(timeout=TIMEOUT * 1000)  # its legend
    img = _image(charts.first.locator("canvas").first.screenshot(timeout=TIMEOUT * 1000))
    r, g, b = (int(palette.FORCE[0][1][i : i + 2], 16) for i in (1, 3, 5))  # the F_x line's colour
    line = (np.abs(img[..., 0] - r) < 40) & (np.abs(img[..., 1] - g) < 40) & (np.abs(img[..., 2] - b) < 40)
    assert line.sum() > 20, "the force chart draws no line"


def test_kf_slider_changes_the_gain_in_the_running_simulation(app: App) -> None:
    app.tab("Controller")
    thumb = app.input_for("K_f").locator("[role=slider]")
    thumb.wait_for(timeout=TIMEOUT * 1000)
    before = float(thumb.get_attribute("aria-valuenow"))
    thumb.focus()
    for _ in range(4):
        thumb.press("ArrowRight")
    expected = 10 ** (before + 0.2)
    wait_for(
        lambda: np.allclose(shared(app.lab).runner.query(lambda s: s.law.Kf), expected, rtol=1e-6),
        what=f"K_f = {expected:.3g} in the simulation",
    )
    assert shared(app.lab).runner.snapshot.t > 0 and shared(app.lab).runner.snapshot.stop is None


def test_choosing_a_force_type_changes_the_applied_force(app: App) -> None:
    app.tab("Force")
    app.input_for("force").click()
    app.page.get_by_role("option", name="sine", exact=True).click(timeout=TIMEOUT * 1000)
    wait_for(lambda: shared(app.lab).runner.query(lambda s: s.force.name) == "sine", what="the sine force")
    t = shared(app.lab).runner.snapshot.t
    wait_for(lambda: shared(app.lab).runner.snapshot.t > t + 0.2, what="time to pass")
    snap = shared(app.lab).runner.snapshot
    expected = np.array([50.0, 20.0]) * np.sin(2 * np.pi * snap.t / 10.0)
    assert np.allclose(snap.row[[C["f_x"], C["f_y"]]], expected, atol=1.0)


def test_dragging_the_handle_applies_a_force_that_f_hat_follows(app: App) -> None:
    lab = app.lab
    shared(lab).commands.load(Scenario(trajectory="hold"))  # the end-effector's target stays put
    wait_for(lambda: shared(lab).runner.snapshot.t > 4.0, what="the hold scenario to settle")
    axis = np.array([1.0, 0.0, 0.0])  # pulled along world x
    # On a loaded machine SwiftShader can draw a frame or two behind the server; a press that misses
    # the ball is retried from a fresh projection (the assertion is about the drag, not the aim).
    for _attempt in range(3):
        time.sleep(1.0)
        p_handle = np.array(shared(lab).scene.handle.position)
        grab = app.project(p_handle)
        ahead = app.project(p_handle + 0.1 * axis)
        direction = (ahead - grab) / np.linalg.norm(ahead - grab)
        app.page.mouse.move(*grab)
        app.page.mouse.down()
        for k in range(1, 11):
            app.page.mouse.move(*(grab + direction * 8.0 * k))
            time.sleep(0.03)
        try:
            wait_for(lambda: shared(lab).runner.snapshot.drag_handle is not None, timeout=8.0, what="the drag")
            break
        except AssertionError:
            app.page.mouse.up()
    try:
        wait_for(lambda: shared(lab).runner.snapshot.drag_handle is not None, what="the drag to reach the server")
        wait_for(lambda: app.row("f_x", "f_y") @ axis[:2] > 10.0, what="a spring force along the pull")
        held = shared(lab).runner.snapshot.drag_handle
        assert held is not None and (held - p_handle[:2]) @ axis[:2] > 0.02  # the handle moved along it
        F = app.row("f_x", "f_y")
        assert abs(F @ np.array([-axis[1], axis[0]])) < 0.3 * (F @ axis[:2]), f"force {F} is not along the drag"
        assert panel(lab).panels.force.value == "drag"
        wait_for(
            lambda: (lambda f, fh: fh[0] > 0.8 * f[0] and np.linalg.norm(fh - f) < 0.3 * np.linalg.norm(f))(
                app.row("f_x", "f_y"), app.row("f_x_hat", "f_y_hat")
            ),
            what="F̂ to follow F",
        )
    finally:
        app.page.mouse.up()
    wait_for(lambda: np.allclose(app.row("f_x", "f_y"), 0.0), what="the force to return to 0 on release")
    wait_for(
        lambda: np.allclose(np.asarray(shared(lab).scene.handle.position)[:2], app.row("x_ee", "y_ee"), atol=0.02),
        what="the ball to stay on the end-effector",
    )
    assert not [e for e in app.errors if DRAG_NOTE not in e], app.errors


def test_compare_with_shows_a_twin_and_its_chart(app: App) -> None:
    lab = app.lab
    app.tab("Controller")
    app.input_for("compare with").click()
    app.page.get_by_role("option", name="none", exact=True).click(timeout=TIMEOUT * 1000)
    wait_for(lambda: shared(lab).runner.snapshot.twin is not None, what="the twin in the simulation")
    wait_for(lambda: shared(lab).runner.snapshot.t > 2.0, what="2 s of the twin")
    charts = app.page.locator(".uplot")
    wait_for(lambda: charts.count() == len(CHARTS) + 1, what="the comparison chart in the page")
    assert "its twin" in charts.first.inner_text(timeout=TIMEOUT * 1000)
    wait_for(lambda: "Twin (none" in app.page.locator("body").inner_text(), what="the twin on the status line")
    app.input_for("compare with").click()
    app.page.get_by_role("option", name=COMPARE_OFF, exact=True).click(timeout=TIMEOUT * 1000)
    wait_for(lambda: shared(lab).runner.snapshot.twin is None, what="the twin to go")
    wait_for(lambda: charts.count() == len(CHARTS), what="the comparison chart to hide")
    assert not [e for e in app.errors if DRAG_NOTE not in e], app.errors
