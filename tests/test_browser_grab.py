"""Pressing on the robot's end-effector and pulling, in a real browser, on the paper path at 1x.

A student aims at the end-effector as the page shows it and pulls: the press must take hold (a
spring force in the charts, the force menu on *drag*) and must not orbit or zoom the camera; the
release drops the force. Ten presses, at least nine hold.

Where the page shows the end-effector: on a loaded 2-core machine SwiftShader draws the scene
seconds behind the server (the robot moves ~0.4 m/s at 1x), so a press aimed at the server's
present (project_to_page) lands ~80 px ahead of the robot a person sees. The test aims as a person
does: at the ball the page drew.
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
from chromium import app_page, project_to_page, require_chromium
from live_app import shared

from app.sim.recorder import COLUMN_INDEX as C
from app.sim.scenario import Scenario
from app.ui.server import AppServer, Rates

pytestmark = pytest.mark.browser

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

VIEWPORT = {"width": 1280, "height": 800}
TIMEOUT = 30.0  # [s] generous: SwiftShader on a loaded 2-core machine
PRESSES, HOLDS = 10, 9
#: Where to save a screenshot taken while a press holds (looked at by a person; None: not saved).
SHOT = os.environ.get("MM_LAB_GRAB_SHOT")
#: A path prefix: a screenshot at every press, named by where it aims (debugging misses; None: none).
MISS_SHOTS = os.environ.get("MM_LAB_GRAB_PRESSES")

wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.05)


@pytest.fixture(scope="module")
def page() -> Iterator[tuple[AppServer, Any, list[str]]]:
    lab = AppServer(Scenario(), port=0, lessons=[], rates=Rates(scene=15.0, plots=4.0, paths=1.0, status=3.0))
    lab.start()
    try:
        with app_page(lab, VIEWPORT, TIMEOUT) as (pg, errors):
            yield lab, pg, errors
    finally:
        lab.stop()


def _camera(lab: AppServer) -> tuple[np.ndarray, float]:
    """The client camera's orientation and distance to what it looks at (an orbit or zoom changes one)."""
    cam = next(iter(lab.clients().values())).camera._state
    return np.asarray(cam.wxyz, dtype=float), float(np.linalg.norm(np.asarray(cam.position) - np.asarray(cam.look_at)))


def _ee(lab: AppServer) -> np.ndarray:
    """Where the end-effector is drawn (world, at the ball's centre)."""
    return np.asarray(shared(lab).scene.handle.position, dtype=float)


def _ball_on_page(pg: Any) -> np.ndarray | None:
    """Where the page draws the translucent magenta ball (CSS px), or None: not seen."""
    import io

    from PIL import Image

    # the whole page (CSS px at scale 1): the first <canvas> is not always the 3D view's
    img = np.asarray(Image.open(io.BytesIO(pg.screenshot(timeout=TIMEOUT * 1000))).convert("RGB"), dtype=float)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    # the ball's light pink (~254, 221, 249 over the floor), not the purple trail nor the red arrow
    ball = (r > 225) & (b > 215) & (g < r - 22) & (g < b - 18) & (np.abs(r - b) < 25)
    if ball.sum() < 30:
        return None
    v, u = np.nonzero(ball)
    return np.array([np.median(u), np.median(v)])


def _aim(lab: AppServer, pg: Any) -> np.ndarray:
    """Where the page shows the end-effector, as a person aims (CSS px): the ball as the page drew it
    (the server's projection if no ball is seen)."""
    seen = _ball_on_page(pg)
    if seen is not None:
        return seen
    return project_to_page(pg, next(iter(lab.clients().values())).camera, _ee(lab))


def _press_and_pull(lab: AppServer, pg: Any, direction: np.ndarray) -> tuple[bool, str]:
    """One press where the page shows the end-effector, and a pull; (held?, what was seen)."""
    runner = shared(lab).runner
    start = _aim(lab, pg)
    before = _camera(lab)
    pg.mouse.move(*start)
    if MISS_SHOTS:
        pg.screenshot(path=f"{MISS_SHOTS}-{time.monotonic():.0f}-{start[0]:.0f}-{start[1]:.0f}.png")
    pg.mouse.down()
    held = False
    seen = ""
    try:
        for k in range(1, 13):
            pg.mouse.move(*(start + direction * 10.0 * k))
            time.sleep(0.03)
        try:
            wait_for(lambda: runner.snapshot.drag_handle is not None, timeout=20.0, what="the press to hold")
            force = shared(lab).plots.handles[0]
            wait_for(
                lambda: float(np.hypot(runner.snapshot.row[C["f_x"]], runner.snapshot.row[C["f_y"]])) > 5.0,
                timeout=8.0,
                what="a spring force",
            )
            wait_for(
                lambda: float(np.hypot(np.asarray(force.data[1])[-1], np.asarray(force.data[2])[-1])) > 5.0,
                timeout=8.0,
                what="F in the chart",
            )
            held = True
            if SHOT and not Path(SHOT).exists():
                pg.screenshot(path=SHOT)
        except AssertionError as exc:
            seen = str(exc)
    finally:
        pg.mouse.up()
    wxyz, distance = before
    after_wxyz, after_distance = _camera(lab)
    if abs(float(np.dot(wxyz, after_wxyz))) < 0.9999 or abs(after_distance - distance) > 0.01:
        seen += f" the camera moved: {wxyz} -> {after_wxyz}, {distance:.3f} -> {after_distance:.3f} m"
        held = False
    return held, seen


def test_presses_on_the_end_effector_hold_and_pull(page: tuple[AppServer, Any, list[str]]) -> None:
    lab, pg, errors = page
    runner = shared(lab).runner
    wait_for(lambda: runner.snapshot.t > 2.0 and shared(lab).frames > 10, what="the robot moving")
    wait_for(lambda: not shared(lab).scene._framing, what="the camera framed")
    # a person presses on what the page shows: wait until the page has drawn the ball (CI: the first
    # press, aimed at the server's projection before SwiftShader drew the ball, once missed)
    wait_for(lambda: _ball_on_page(pg) is not None, what="the ball drawn on the page")
    assert runner.snapshot.scenario.trajectory == "paper" and runner.speed == 1.0
    holds, misses = 0, []
    for angle in np.linspace(0.0, 2 * np.pi, PRESSES, endpoint=False):
        held, seen = _press_and_pull(lab, pg, np.array([np.cos(angle), np.sin(angle)]))
        holds += held
        print(f"press at {np.degrees(angle):.0f} deg: {'held' if held else 'missed'} {seen}")
        if not held:
            misses.append(seen)
        wait_for(lambda: runner.snapshot.drag_handle is None, what="the release")
        if held:
            wait_for(lambda: np.hypot(*runner.snapshot.row[[C["f_x"], C["f_y"]]]) < 1e-9, what="the force dropped")
        time.sleep(1.0)
    assert holds >= HOLDS, f"{holds} of {PRESSES} presses held: {misses}"
    assert runner.snapshot.scenario.force == "drag"
    # viser 1.1.1's scene-node drag calls preventDefault in a passive listener: a harmless console error
    assert not [e for e in errors if "WebGL" not in e and "passive event listener" not in e], errors
