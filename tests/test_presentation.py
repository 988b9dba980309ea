"""Presentation mode's sizing and the page's size reports (#11 B2; the page itself: test_browser_presentation)."""

from __future__ import annotations

import functools

import polling
import pytest
from live_app import shared
from viser_wire import WireSwarm

from app.sim.scenario import Scenario
from app.ui.page.page_script import KEY_HELP, parse_message, parse_size
from app.ui.page.presentation import CHART_CHROME, PANEL_CHROME, WIDTH_BOUNDS, chart_height, panel_width
from app.ui.panel.keys import help_markdown
from app.ui.server import AppServer


def test_the_page_reports_its_size_and_nothing_else_passes_as_one() -> None:
    assert parse_message("size:853x480|4") == ("size", "853x480")
    assert parse_size("853x480") == (853, 480)
    for bad in ("size:853|4", "size:-1x480|4", "size:1e3x480|4", "size:123456x1|4", "size:853x480"):
        assert parse_message(bad) is None, bad


@pytest.mark.parametrize("height", [480, 720, 900, 1080])
@pytest.mark.parametrize("n", [1, 2, 3])
def test_the_charts_fill_the_page_height(height: int, n: int) -> None:
    h = chart_height(height, n)
    used = PANEL_CHROME + n * (h + CHART_CHROME)
    assert used <= height + 1 or h == 100  # they fit, unless at the smallest legible plot
    assert used >= height - n  # and leave no more than rounding unused
    assert chart_height(height, 1) > chart_height(height, 2) > chart_height(height, 3) or height == 480


def test_the_panel_takes_a_share_of_the_page_within_bounds() -> None:
    lo, hi = WIDTH_BOUNDS
    assert panel_width(600) == lo and panel_width(4000) == hi
    assert lo < panel_width(1600) < hi


def test_the_help_overlay_lists_every_key() -> None:
    text = help_markdown(KEY_HELP)
    for key, what in KEY_HELP:
        assert f"| **{key}** | {what} |" in text


def test_a_locked_presenter_viewer_may_present_but_not_pause(swarm: WireSwarm) -> None:
    """p is a view of one's own page (no gate); space changes the run (gated): README's claim."""
    lab = AppServer(Scenario(), port=0, lessons=[], mode="presenter", passcode="4321", wait_for_client=False).start()
    try:
        (viewer,) = swarm.connect(lab.urls()[0], 1)
        polling.wait_for(functools.partial(viewer.has, "page"), timeout=20.0, what="the page channel")
        session, client_id = shared(lab), next(iter(lab.clients()))
        swarm.set_value(viewer, viewer.find("page"), "key:space|1")
        swarm.set_value(viewer, viewer.find("page"), "key:p|2")
        polling.wait_for(lambda: client_id in session.presentations, timeout=20.0, what="presentation mode")
        assert not session.runner.paused  # the locked viewer's space was refused
    finally:
        lab.stop()
