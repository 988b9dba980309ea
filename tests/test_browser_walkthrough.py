"""Issue 11's walkthrough defects in a real page (Debian Chromium on SwiftShader, driven by playwright):
switching the trajectory mid-run (A2), typing a gain (A3), orbit and zoom while following (A4),
legible charts (A5) and grabbing the drag handle on a moving robot (A8).

One server and one page for the module. Charts are read through viser's uPlot testpoint
(`window.__viserTestpoints.uplots`: the chart objects the page draws).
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
from live_app import panel, shared

from app.sim.recorder import COLUMN_INDEX as C
from app.sim.scenario import Scenario
from app.ui.server import AppServer, Rates

#: viser 1.1.1's scene-node drag calls preventDefault in a passive pointer listener: Chromium logs
#: this console error on every grab (harmless: the drag and the locked camera work).
DRAG_NOTE = "Unable to preventDefault inside passive event listener"

pytestmark = [pytest.mark.browser, pytest.mark.slow]

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

VIEWPORT = {"width": 1280, "height": 720}
TIMEOUT = 25.0  # [s] SwiftShader on a shared machine
wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.05)

#: Per chart: title, y range, tick values and labels, the widest label against the axis width, and
#: where the legend sits against the chart's canvas (CSS px).
CHARTS_JS = """() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(tp => {
  const c = tp.chart, a = c.axes[1], title = c.root.querySelector('.u-title');
  const ctx = document.createElement('canvas').getContext('2d');
  ctx.font = a.font[0].replace(/[0-9.]+px/, (a.font[2] || a.font[1]) + 'px');
  const labels = (a._values || []).map(String);
  const legend = c.root.querySelector('.u-legend'), canvas = c.root.querySelector('canvas');
  return {
    title: title ? title.textContent : '', min: c.scales.y.min, max: c.scales.y.max,
    splits: a._splits || [], labels: labels,
    widest: Math.max(0, ...labels.map(v => ctx.measureText(v).width)),
    room: a._size - (a.gap || 0) - ((a.ticks && a.ticks.show !== false) ? (a.ticks.size || 0) : 0),
    legend_top: legend ? legend.getBoundingClientRect().top : null,
    canvas_bottom: canvas.getBoundingClientRect().bottom,
    legend_text: legend ? legend.textContent : '',
  };
})"""


class Page:
    """The server, the page and its one client."""

    def __init__(self, lab: AppServer, page: Any, errors: list[str]) -> None:
        self.lab, self.page, self.errors = lab, page, errors

    @property
    def client(self) -> Any:
        return next(iter(self.lab.clients().values()))

    def tab(self, name: str) -> None:
        box = self.page.get_by_role("tab", name=name).bounding_box(timeout=TIMEOUT * 1000)
        self.page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)

    def body(self) -> str:
        return str(self.page.locator("body").inner_text())

    def offset(self) -> np.ndarray:
        cam = self.client.camera
        return np.asarray(cam.position) - np.asarray(cam.look_at)

    def project(self, p_world: np.ndarray) -> np.ndarray:
        """World point -> page CSS pixels through the client's camera."""
        return project_to_page(self.page, self.client.camera, p_world)


@pytest.fixture(scope="module")
def app() -> Iterator[Page]:
    lab = AppServer(Scenario(), port=0, lessons=[], rates=Rates(scene=15.0, plots=4.0, paths=1.0, status=3.0))
    lab.start()
    try:
        with app_page(lab, VIEWPORT, TIMEOUT, close_notice=True) as (page, errors):
            yield Page(lab, page, errors)
    finally:
        lab.stop()


def test_a2_choosing_a_trajectory_mid_run_restarts_it(app: Page) -> None:
    lab = app.lab
    wait_for(lambda: shared(lab).runner.snapshot.t > 4.0, what="4 s on the paper trajectory")
    generation = shared(lab).runner.snapshot.generation
    app.tab("Run")
    app.page.get_by_label("trajectory", exact=True).click(timeout=TIMEOUT * 1000)
    app.page.get_by_role("option", name="hold", exact=True).click(timeout=TIMEOUT * 1000)
    wait_for(lambda: shared(lab).runner.snapshot.generation > generation, what="the restart")
    assert shared(lab).runner.snapshot.scenario.trajectory == "hold" and shared(lab).runner.snapshot.t < 2.0
    wait_for(lambda: "restarted at t = 0" in app.body(), what="the status line saying so")
    wait_for(lambda: shared(lab).runner.snapshot.t > 4.0, what="4 s on the hold trajectory")
    assert shared(lab).runner.snapshot.stop is None, shared(lab).runner.snapshot.stop
    assert not [e for e in app.errors if DRAG_NOTE not in e], app.errors


def test_a3_the_gain_box_takes_the_value_typed(app: Page) -> None:
    lab = app.lab
    app.tab("Controller")
    box = app.page.get_by_label("type K_f", exact=True)  # its label names it (A11)
    assert box.input_value(timeout=TIMEOUT * 1000) == "0.005"  # the value, not its log10
    for typed, value in (("0.001", 1e-3), ("1e-4", 1e-4)):
        # Typed as a user types, Enter at once: the first key goes out and the rest wait in the
        # panel's 50 ms throttle, where viser let the form's submit replace them (CI lost a value).
        box.click()
        app.page.keyboard.press("Control+A")
        app.page.keyboard.type(typed)
        app.page.keyboard.press("Enter")
        wait_for(
            lambda v=value: np.allclose(shared(lab).runner.query(lambda s: s.law.Kf), v, rtol=1e-12),  # type: ignore[misc]
            what=f"K_f = {value:g} exactly in the simulation",
        )
    box.fill("1e-9")
    box.press("Enter")
    wait_for(lambda: "refused" in app.body(), what="the refusal on the status line")
    wait_for(lambda: box.input_value() == "0.0001", what="the box restored")
    assert np.allclose(shared(lab).runner.query(lambda s: s.law.Kf), 1e-4, rtol=1e-12)  # not clamped to 1e-8
    assert shared(lab).runner.snapshot.stop is None
    shared(lab).commands.change(Kf=(5e-3,))


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0))))


@pytest.mark.skipif(
    os.environ.get("CI") == "true",
    reason="mouse orbit on SwiftShader is load-dependent here (0 deg seen at load 3 on the branch itself); "
    "tests/test_camera.py holds the follow camera's logic in CI",
)
def test_a4_orbit_and_zoom_work_while_following(app: Page) -> None:
    lab = app.lab
    shared(lab).commands.load(Scenario())  # the paper trajectory: the robot drives away
    app.page.evaluate("() => document.activeElement && document.activeElement.blur()")  # A3 typed in a box
    app.tab("Run")
    assert app.page.get_by_label("follow robot", exact=True).is_checked()
    time.sleep(2.0)
    box = app.page.locator("canvas").first.bounding_box()
    x, y = box["x"] + 0.5 * box["width"], box["y"] + 0.8 * box["height"]
    # A loaded software renderer can draw a frame per 100+ ms, and a drag it never saw is not a
    # failure of the follow camera: try again, slower each time (the check itself does not change).
    for pause in (0.03, 0.1, 0.25):
        before = app.offset()
        app.page.mouse.move(x, y)
        app.page.mouse.down()
        for k in range(1, 16):  # orbit: drag left 300 px
            app.page.mouse.move(x - 20.0 * k, y)
            time.sleep(pause)
        app.page.mouse.up()
        for _ in range(5):  # zoom in
            app.page.mouse.wheel(0, -200)
            time.sleep(pause)
        time.sleep(3.0)  # following carries on
        after = app.offset()
        turned, zoomed = _angle(before, after), np.linalg.norm(after) / np.linalg.norm(before)
        if turned > 15.0 or zoomed < 0.85:
            break
    assert turned > 15.0 or zoomed < 0.85, f"the orbit/zoom did not stick: turned {turned:.1f}°, zoom ×{zoomed:.2f}"
    time.sleep(2.0)
    later = app.offset()
    assert _angle(after, later) < 5.0 and abs(np.linalg.norm(later) / np.linalg.norm(after) - 1.0) < 0.1
    row = shared(lab).runner.snapshot.row
    desired = np.array([0.5 * (row[C["x_p_d"]] + row[C["x_ee_d"]]), 0.5 * (row[C["y_p_d"]] + row[C["y_ee_d"]])])
    look_at = np.asarray(app.client.camera.look_at)[:2]
    assert np.linalg.norm(look_at - desired) < 0.5, "the camera stopped following the robot"
    assert row[C["x_p"]] > 1.0  # the robot did drive on meanwhile


def test_a5_charts_floor_round_off_and_label_their_ticks(app: Page) -> None:
    lab = app.lab
    generation = shared(lab).runner.snapshot.generation
    shared(lab).commands.load(Scenario(controller="measured"))  # errors decay to round-off (~1e-13 m)
    shared(lab).commands.set_speed(4.0)
    try:
        # the previous run may be past 38 s already: wait for the load to reach the simulation first
        wait_for(lambda: shared(lab).runner.snapshot.generation > generation, what="the measured run")
        wait_for(lambda: shared(lab).runner.snapshot.t > 38.0, timeout=60.0, what="38 s simulated")
        window = shared(lab).runner.sim.recorder.window(20.0)
        e_ee = np.hypot(window[:, C["e_x_ee"]], window[:, C["e_y_ee"]])
        assert e_ee.max() < 1e-6, "the errors are not at round-off: the test needs another scenario"
        time.sleep(1.0)
        charts = {c["title"]: c for c in app.page.evaluate(CHARTS_JS)}
    finally:
        shared(lab).commands.set_speed(1.0)
    errors = charts["Tracking errors [mm]"]
    assert errors["min"] <= 0.0 and errors["max"] >= 1.0  # the floor: 0 to 1 mm, noise drawn flat at 0
    for chart in charts.values():
        splits, labels = np.asarray(chart["splits"], dtype=float), chart["labels"]
        shown = [label for label in labels if label]
        assert len(set(shown)) == len(shown), f"{chart['title']}: repeated tick labels {labels}"
        if "arcsinh" not in chart["title"]:
            assert len(shown) >= 2, f"{chart['title']}: one tick label only {labels}"
            steps = np.diff(splits)
            assert np.allclose(steps, steps[0], rtol=1e-6), f"{chart['title']}: unequal ticks {splits}"
            parsed = np.array([float(label.replace("−", "-").replace(",", "")) for label in labels])
            assert np.allclose(parsed, splits, atol=0.01 * steps[0]), f"{chart['title']}: {labels} for {splits}"
        assert chart["widest"] <= chart["room"], f"{chart['title']}: labels {labels} wider than the axis"
        assert chart["legend_top"] >= chart["canvas_bottom"] - 1.0, f"{chart['title']}: legend over the axis"
    psi = next(c for title, c in charts.items() if "arcsinh" in title)
    assert psi["max"] >= 1000.0 and psi["min"] <= -1000.0  # Theorem 3 drives some ratios past ±150
    assert "m_c" in psi["legend_text"]


def _amber_ball(app: Page) -> np.ndarray:
    """Where the page draws the handle's magenta ball (CSS px), as a user would aim at it."""
    canvas = app.page.locator("canvas").first
    box = canvas.bounding_box()
    img = np.asarray(_png(canvas.screenshot(timeout=TIMEOUT * 1000)), dtype=float)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    # the translucent ball's light pink (~254, 221, 249 over the floor), not the purple trail nor the red arrow
    ball = (r > 225) & (b > 215) & (g < r - 22) & (g < b - 18) & (np.abs(r - b) < 25)
    assert ball.sum() > 30, f"no magenta ball marks the drag handle ({ball.sum()} px)"
    v, u = np.nonzero(ball)
    scale = np.array([box["width"] / img.shape[1], box["height"] / img.shape[0]])
    return np.array([box["x"], box["y"]]) + np.array([u.mean(), v.mean()]) * scale


def test_a8_the_drag_handle_is_grabbed_on_a_moving_robot(app: Page) -> None:
    lab = app.lab
    shared(lab).commands.load(Scenario())  # the paper trajectory: the handle moves with the robot
    # SwiftShader on a shared 2-core machine draws a frame every 0.5-5 s (a canvas screenshot took
    # 5 s here): at 1x the handle moves 0.2-1 m between what the page shows and the grab, so the
    # robot drives at 0.25x (5 cm/s), a lag a person on a real GPU (~50 ms) never sees.
    shared(lab).commands.set_speed(0.25)
    wait_for(lambda: shared(lab).runner.snapshot.t > 1.0, what="the robot moving")
    axis = np.array([1.0, 0.0, 0.0])  # pulled along world x
    grabbed = False
    for _attempt in range(3):
        grab = _amber_ball(app)  # where the page shows the ball, as a person aims
        p_handle = np.array(shared(lab).scene.handle.position)
        along = app.project(p_handle + 0.1 * axis) - app.project(p_handle)
        direction = along / np.linalg.norm(along)
        app.page.mouse.move(*grab)
        app.page.mouse.down()
        for k in range(1, 11):
            app.page.mouse.move(*(grab + direction * 8.0 * k))
            time.sleep(0.03)
        try:
            wait_for(lambda: shared(lab).runner.snapshot.drag_handle is not None, timeout=6.0, what="the drag")
            grabbed = True
            break
        except AssertionError:
            app.page.mouse.up()
    try:
        assert grabbed, "three grabs aimed at the moving handle missed"
        # the status line the page is sent (it shows 8 s; a page seconds behind may read it after)
        wait_for(
            lambda: "drag replaces the constant force" in panel(lab).panels.status.content.replace("\\", ""),
            what="the notice that the drag replaced F",
        )
        assert shared(lab).runner.snapshot.scenario.force == "drag"
    finally:
        app.page.mouse.up()
        shared(lab).commands.set_speed(1.0)
    wait_for(lambda: shared(lab).runner.snapshot.drag_handle is None, what="the release")
    assert not [e for e in app.errors if DRAG_NOTE not in e], app.errors


def _png(data: bytes) -> Any:
    import io

    from PIL import Image

    return Image.open(io.BytesIO(data)).convert("RGB")
