"""A control's hint never covers the controls around it (issue #18: the timeline's covered Play/Step/Reset,
the K_f box's the K slider), in a real browser at 1280x800."""

from __future__ import annotations

import functools
import re
from collections.abc import Iterator
from typing import Any

import polling
import pytest
from chromium import app_page, require_chromium

from app.sim.scenario import Scenario
from app.ui.server import AppServer, Rates

pytestmark = pytest.mark.browser

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

VIEWPORT = {"width": 1280, "height": 800}
TIMEOUT = 30.0
wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.1)


@pytest.fixture(scope="module")
def page() -> Iterator[Any]:
    lab = AppServer(Scenario(), port=0, lessons=[], rates=Rates(scene=5.0, plots=2.0, paths=1.0, status=2.0))
    lab.start()
    try:
        with app_page(lab, VIEWPORT, TIMEOUT) as (pg, _errors):
            yield pg
    finally:
        lab.stop()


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
