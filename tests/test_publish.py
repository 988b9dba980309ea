"""`mm-lab publish`: the page holds the run, and plays from file:// in Chromium with the network blocked.

Set MM_LAB_PUBLISH_SCREENSHOT=docs/publish.png to save the README's screenshot (1600x900) on the way.
"""

from __future__ import annotations

import functools
import io
import itertools
import json
import os
import re
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import polling
import pytest
from chromium import close_notices, launch_chromium, require_chromium

from app.cli import main
from app.sim.recorder import Recording
from app.sim.recording_io import read_recording
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation

TIMEOUT = 30.0  # [s] SwiftShader on 2 busy cores: the page takes a few seconds to decode and draw
SCREENSHOT = os.environ.get("MM_LAB_PUBLISH_SCREENSHOT")
wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.1)


@pytest.fixture(scope="module")
def published(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Recording]:
    """A 6 s Theorem 3 run under a square force (F flips at 2 and 4 s), published with the CLI."""
    folder = tmp_path_factory.mktemp("publish")
    rec = Simulation(Scenario(duration=6.0, force="square", force_period=4.0)).run()
    rec.write_csv(folder / "run.csv")
    assert main(["publish", str(folder / "run.csv"), "--out", str(folder / "run.html"), "--quiet"]) == 0
    return folder / "run.html", read_recording(folder / "run.csv").recording


def _page_data(html: str) -> dict[str, Any]:
    found = re.search(r'<script type="application/json" id="mmlab-data">(.*?)</script>', html, re.S)
    assert found is not None
    return dict(json.loads(found.group(1)))


def test_the_page_holds_the_run(published: tuple[Path, Recording]) -> None:
    path, rec = published
    html = path.read_text(encoding="utf-8")
    data = _page_data(html)
    assert np.array_equal(data["t"], np.round(rec.data[:, 0], 6))  # every row: 601 < MAX_POINTS
    titles = [c["title"] for c in data["charts"]]
    assert len(titles) == 4 and any("Ψ̂" in t for t in titles)  # adaptive: the Psi_hat/Psi chart is there
    force = next(c for c in data["charts"] if c["title"].startswith("Force"))
    f_x = np.array(force["series"][0]["y"])
    assert np.allclose(f_x, rec.column("f_x"), rtol=1e-4) and set(np.sign(f_x)) == {-1.0, 1.0}
    assert "controller" in dict(data["scenario"]) and data["status"].startswith("✓ Run completed")
    assert "window.__VISER_EMBED_DATA__=" in html
    # one file: no script, style, image or font is fetched from anywhere (the browser test blocks them too)
    assert not re.search(r"""<(script|link|img)[^>]*\s(src|href)=["']?(https?:)?//""", html)


def test_an_estimated_run_has_no_psi_chart_and_the_size_fits_a_course_page(tmp_path: Path) -> None:
    rec = Simulation(Scenario(controller="estimated", duration=8.0)).run()
    rec.write_csv(tmp_path / "run.csv")
    assert main(["publish", str(tmp_path / "run.csv"), "--quiet"]) == 0  # default --out: run.html beside it
    html = (tmp_path / "run.html").read_text(encoding="utf-8")
    assert not any("Ψ̂" in c["title"] for c in _page_data(html)["charts"])
    assert (tmp_path / "run.html").stat().st_size < 5e6  # an 8 s run, "well under 25 MB"


# -- in the browser ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def chromium_browser() -> Iterator[Any]:
    """One Chromium for the module's pages (one sync Playwright at a time: a second inside it is refused)."""
    sync_api = pytest.importorskip("playwright.sync_api")
    require_chromium()
    with sync_api.sync_playwright() as pw:
        browser = launch_chromium(pw)
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def page(published: tuple[Path, Recording], chromium_browser: Any) -> Iterator[tuple[Any, list[str], list[str]]]:
    """The published file opened from file:// with every non-file request aborted."""
    blocked: list[str] = []
    errors: list[str] = []
    page = chromium_browser.new_page(viewport={"width": 1600, "height": 900})

    def route(r: Any) -> None:
        if r.request.url.startswith(("file:", "data:", "blob:")):
            r.continue_()
        else:
            blocked.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(published[0].as_uri())
    yield page, blocked, errors
    page.close()


def _time(page: Any) -> float:
    return float(page.eval_on_selector("#mmlab-time", "e => e.dataset.t || 'nan'"))


def _scene_pixels(page: Any) -> np.ndarray:
    """The 3D view as RGB floats (the player's canvas, without its bar)."""
    import matplotlib.image

    box = page.locator("#root canvas").first.bounding_box()
    png = page.screenshot(clip={"x": box["x"], "y": box["y"], "width": box["width"], "height": box["height"]})
    return np.asarray(matplotlib.image.imread(io.BytesIO(png), format="png"))[..., :3]


def _colourful(rgb: np.ndarray) -> np.ndarray:
    """Saturated pixels: the robot, its arrows, trails and paths (the ground grid is grey on white)."""
    return np.asarray(rgb.max(axis=-1) - rgb.min(axis=-1) > 0.25)


def _chart_ink(page: Any) -> list[int]:
    """Drawn (non-transparent) pixels of each chart canvas."""
    return list(
        page.eval_on_selector_all(
            ".mmlab-chart canvas",
            """cs => cs.map(c => { const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                 let n = 0; for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++; return n; })""",
        )
    )


@pytest.mark.browser
@pytest.mark.slow
def test_the_page_plays_offline_with_charts_that_follow(page: tuple[Any, list[str], list[str]]) -> None:
    page_, blocked, errors = page
    wait_for(lambda: _time(page_) > 0.05, what="the replay to start playing")
    wait_for(lambda: int(_colourful(_scene_pixels(page_)).sum()) > 300, what="the robot drawn in the 3D view")
    ink = _chart_ink(page_)
    assert len(ink) == 4 and min(ink) > 2000, ink
    # playing: the clock, the robot's pixels and the chart cursors all move
    t_a, scene_a = _time(page_), _colourful(_scene_pixels(page_))
    cursor_a = page_.eval_on_selector(".mmlab-chart canvas", "c => c.toDataURL()")
    time.sleep(1.5)
    t_b, scene_b = _time(page_), _colourful(_scene_pixels(page_))
    assert t_b != t_a
    assert int((scene_a != scene_b).sum()) > 50, "the robot did not move on screen"
    assert page_.eval_on_selector(".mmlab-chart canvas", "c => c.toDataURL()") != cursor_a
    if SCREENSHOT:
        _save_screenshot(page_, Path(SCREENSHOT))
    assert blocked == [] and errors == [], (blocked, errors)


#: Records (performance.now() [ms], the player's time [s]) each time viser's scrub bar shows a new time.
_CLOCK_LOG = """() => {
  window.__mmClock = [];
  const thumb = document.querySelector('[role=slider][aria-valuemax]');
  const seen = () => window.__mmClock.push([performance.now(), parseFloat(thumb.getAttribute('aria-valuenow'))]);
  new MutationObserver(seen).observe(thumb, { attributes: true, attributeFilter: ['aria-valuenow'] });
}"""


@pytest.mark.browser
@pytest.mark.slow
def test_playback_follows_the_clock_at_1x(tmp_path: Path, chromium_browser: Any) -> None:
    """#18 item 7: at 1x the replay keeps to the wall clock (SwiftShader draws few frames: it drops the
    others) instead of showing every frame late; the wall clock is the page's performance.now(). A
    30 s run watched for 8 s (a loaded machine's polling from here once took 14 s, and a 20 s run
    looped): the player does not loop while it is watched."""
    Simulation(Scenario(duration=30.0)).run().write_csv(tmp_path / "run.csv")
    assert main(["publish", str(tmp_path / "run.csv"), "--out", str(tmp_path / "run.html"), "--quiet"]) == 0
    page_ = chromium_browser.new_page(viewport={"width": 1600, "height": 900})
    try:
        page_.route("**/*", lambda r: r.continue_() if r.request.url.startswith(("file:", "data:")) else r.abort())
        page_.goto((tmp_path / "run.html").as_uri())
        wait_for(lambda: _time(page_) > 0.05, what="the replay to start playing")
        page_.evaluate(_CLOCK_LOG)
        wait_for(lambda: page_.evaluate("() => window.__mmClock.length") >= 2, what="the player's time moving")
        start = page_.evaluate("() => window.__mmClock[0][0]")
        wait_for(lambda: page_.evaluate("() => performance.now()") - start > 8000, what="8 s of playing")
        log = page_.evaluate("() => window.__mmClock")
    finally:
        page_.close()
    (w0, v0), (w1, v1) = log[0], log[-1]
    played, wall = v1 - v0, (w1 - w0) / 1000.0
    back = [(a, b) for a, b in itertools.pairwise(log) if b[1] < a[1]]
    assert not back, f"the player looped or went back: {back[:3]} in {len(log)} readings from {log[0]} to {log[-1]}"
    assert wall > 5.0 and 0.7 < played / wall < 1.3, (played, wall, len(log))


@pytest.mark.browser
@pytest.mark.slow
def test_clicking_a_chart_seeks_and_pauses(
    page: tuple[Any, list[str], list[str]], published: tuple[Path, Recording]
) -> None:
    page_, blocked, _ = page
    wait_for(lambda: _time(page_) > 0.05, what="the replay to start playing")
    _click_chart(page_, 4.5, 6.0)
    wait_for(lambda: abs(_time(page_) - 4.5) < 0.1, what="the replay to jump to t = 4.5 s")
    seeked = _time(page_)
    time.sleep(0.8)
    assert _time(page_) == seeked, "the replay kept playing after a seek"
    t_rows = published[1].column("t")
    i = int(np.searchsorted(t_rows, _time(page_) + 1e-9)) - 1  # the row shown
    page_.keyboard.press(".")
    wait_for(lambda: abs(_time(page_) - t_rows[i + 1]) < 1e-6, what="'.' to step to the next row")
    page_.keyboard.press(",")
    wait_for(lambda: abs(_time(page_) - t_rows[i]) < 1e-6, what="',' to step back one row")
    assert blocked == []


def _click_chart(page: Any, t: float, t_end: float) -> None:
    """Click the force chart at time t of a run that ends at t_end (seeks the replay)."""
    box = page.locator(".mmlab-chart canvas").nth(1).bounding_box()
    left, right = 52, 8  # the chart's plot margins (page.js PAD)
    page.mouse.click(box["x"] + left + t / t_end * (box["width"] - left - right), box["y"] + box["height"] / 2)


def _save_screenshot(page: Any, path: Path) -> None:
    """The README's picture at t ~ 2.5 s, half a second after a flip, without this machine's software-WebGL notice."""
    close_notices(page)
    _click_chart(page, 2.5, 6.0)
    wait_for(lambda: abs(_time(page) - 2.5) < 0.1, what="the replay to jump to t = 2.5 s")
    time.sleep(1.0)  # SwiftShader: let the 3D view catch up
    path.parent.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(path))
