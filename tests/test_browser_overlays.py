"""What opens over the page leaves what a user looks at next in view, in a real browser at 1280x800
(issue #18): a control's hint never covers the controls around it (the timeline's covered
Play/Step/Reset, the K_f box's the K slider); the ? key map leaves the robot in view."""

from __future__ import annotations

import functools
import re
from collections.abc import Iterator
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
TIMEOUT = 30.0
wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.1)


@pytest.fixture(scope="module")
def served() -> Iterator[tuple[AppServer, Any]]:
    lab = AppServer(Scenario(), port=0, lessons=[], rates=Rates(scene=5.0, plots=2.0, paths=1.0, status=2.0))
    lab.start()
    try:
        with app_page(lab, VIEWPORT, TIMEOUT) as (pg, _errors):
            yield lab, pg
    finally:
        lab.stop()


@pytest.fixture
def page(served: tuple[AppServer, Any]) -> Any:
    return served[1]


def _overlap(a: dict[str, float], b: dict[str, float]) -> bool:
    return (
        a["x"] < b["x"] + b["width"]
        and b["x"] < a["x"] + a["width"]
        and a["y"] < b["y"] + b["height"]
        and (b["y"] < a["y"] + a["height"])
    )


def _hint_box(pg: Any, target: Any) -> dict[str, float]:
    """Hover `target` until its hint shows; the hint's box [CSS px]."""
    target.hover(timeout=TIMEOUT * 1000)
    tip = pg.locator(".mantine-Tooltip-tooltip").last
    wait_for(lambda: tip.count() > 0 and tip.is_visible(), what="the hint")
    pg.wait_for_timeout(600)  # its opening transition
    box = tip.bounding_box()
    assert box is not None
    return box


def _input_for(pg: Any, label: str) -> Any:
    """The input a viser label (its first word exactly `label`) points at."""
    lab = pg.locator("label").filter(has_text=re.compile(rf"^{re.escape(label)}(\s|$)")).first
    lab.wait_for(timeout=TIMEOUT * 1000)
    return pg.locator(f'[id="{lab.get_attribute("for")}"]')


def test_hints_sit_beside_the_panel_not_over_its_controls(page: Any) -> None:
    pg = page
    buttons = [pg.get_by_role("button", name=n, exact=True) for n in ("Pause", "Step 0.1 s", "Reset")]
    around = [b.bounding_box() for b in buttons]
    timeline = _input_for(pg, "timeline")
    tip = _hint_box(pg, timeline.locator("[role=slider]").first)
    own = timeline.bounding_box()
    for box in [*around, own]:
        assert box is not None and not _overlap(tip, box), (tip, box)
    assert tip["x"] >= 0 and tip["y"] >= 0 and tip["x"] + tip["width"] <= VIEWPORT["width"]
    pg.mouse.move(5, 5)
    pg.get_by_role("tab", name="Controller").click(timeout=TIMEOUT * 1000)
    k = _input_for(pg, "K").bounding_box()
    kf = _input_for(pg, "K_f")
    tip = _hint_box(pg, kf.locator("[role=slider]").first)
    for box in (k, kf.bounding_box()):
        assert box is not None and not _overlap(tip, box), (tip, box)


_CANVAS_AT = """([x, y]) => { const e = document.elementFromPoint(x, y); return !!e && e.tagName === 'CANVAS'; }"""


def test_the_key_map_leaves_the_robot_in_view(served: tuple[AppServer, Any]) -> None:
    lab, pg = served
    w, h = VIEWPORT["width"], VIEWPORT["height"]
    spot = next((x, y) for y in (h - 30, h // 2) for x in range(20, w, 20) if pg.evaluate(_CANVAS_AT, [x, y]))
    pg.mouse.click(*spot)
    pg.keyboard.press("?")
    dialog = pg.get_by_role("dialog")
    wait_for(lambda: dialog.count() == 1 and "presentation mode" in dialog.inner_text(), what="the key map")
    pg.wait_for_timeout(800)  # its opening transition
    box = dialog.bounding_box()
    client = next(iter(lab.clients().values()))
    row = shared(lab).runner.snapshot.row
    for name in ("x_p", "x_ee"):
        point = np.array([row[C[name]], row[C[name.replace("x_", "y_")]], 0.2])
        u, v = project_to_page(pg, client.camera, point)
        inside = box["x"] <= u <= box["x"] + box["width"] and box["y"] <= v <= box["y"] + box["height"]
        assert not inside, f"the key map {box} covers the robot's {name} at {(u, v)}"
    pg.keyboard.press("Escape")
    wait_for(lambda: pg.get_by_role("dialog").count() == 0, what="Esc to close it")
