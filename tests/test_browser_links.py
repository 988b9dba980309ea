"""Links in a real page (B4): `URL?lesson=5` and `?controller=none&kf=0.001` set the run, a bad parameter is
named in a notice, and *Copy link* gives a link that reopens the same settings (Debian Chromium, playwright).

Every read of the page waits for its main thread, which SwiftShader keeps busy: the page is polled
slowly and small, and what the simulation runs is read from the server.
"""

from __future__ import annotations

import functools
import html
from collections.abc import Iterator
from typing import Any

import polling
import pytest
from chromium import launch_chromium, require_chromium
from live_app import shared

from app.lesson import discover_lessons
from app.sim.scenario import Scenario
from app.ui.panel.link_panel import COPIED, COPY_BUTTON, LINK_LABEL
from app.ui.server import AppServer, Rates

pytestmark = [pytest.mark.browser, pytest.mark.slow]

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

TIMEOUT = 40.0  # [s] a page's panel under SwiftShader on a loaded 2-core machine
wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.05)
read_page = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.3)
LESSONS = discover_lessons()
FIVE = next(lesson for lesson in LESSONS if lesson.number == 5)


@pytest.fixture(autouse=True)
def notices_stay(monkeypatch: pytest.MonkeyPatch) -> None:
    """A seat's notice stays up 60 s, not 8 s: on a loaded machine the software-rendered page can take
    longer than 8 s to draw the status line a link wrote (seen in CI: lesson 5 loaded, notice never read)."""
    import app.ui.panel.seat

    monkeypatch.setattr(app.ui.panel.seat, "SEAT_NOTICE_SECONDS", 60.0)


@pytest.fixture(scope="module")
def browser() -> Iterator[tuple[AppServer, Any]]:
    lab = AppServer(Scenario(), port=0, lessons=LESSONS, rates=Rates(scene=10.0, plots=2.0, paths=0.5, status=4.0))
    lab.start()
    with playwright_api.sync_playwright() as pw:
        chromium = launch_chromium(pw)
        context = chromium.new_context(viewport={"width": 1024, "height": 768})
        context.grant_permissions(["clipboard-read", "clipboard-write"], origin=lab.urls()[0])
        try:
            yield lab, context.new_page()
        finally:
            context.close()
            chromium.close()
            lab.stop()


def text(page: Any) -> str:
    return html.unescape(str(page.locator("body").inner_text()))


def simulated(lab: AppServer) -> Scenario:
    """The scenario the simulation thread runs now."""
    return shared(lab).runner.query(lambda sim: sim.scenario)  # type: ignore[no-any-return]


def test_a_link_sets_the_run_and_copy_link_reopens_it(browser: tuple[AppServer, Any]) -> None:
    lab, page = browser
    url = lab.urls()[0]
    page.goto(f"{url}/?lesson=5", timeout=TIMEOUT * 1000)
    wait_for(lambda: shared(lab).commands.lesson is FIVE and simulated(lab) == FIVE.scenario, what="lesson 5 loaded")
    read_page(lambda: "link: lesson 5" in text(page), what="the link's notice")
    page.goto(f"{url}/?controller=none&kf=0.001&gain=3", timeout=TIMEOUT * 1000)
    wait_for(lambda: simulated(lab) == Scenario(controller="none", Kf=(0.001,)), what="controller none, K_f = 0.001")
    notice = read_page(lambda: "'gain'" in text(page) and text(page), what="the bad parameter named")
    assert "controller = none, K_f = 0.001; ignored unknown parameter 'gain'" in notice
    # Copy link: the link in its field and on the clipboard (localhost is a secure context)
    button = page.locator(f"button:has-text('{COPY_BUTTON}')")  # the Run tab is open
    button.evaluate("b => b.scrollIntoView({block: 'center'})")  # playwright's own waits for a still panel: ~13 s
    box = button.bounding_box(timeout=TIMEOUT * 1000)
    page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)  # a user's click: clipboard allowed
    read_page(lambda: COPIED in text(page), what="the copied notice")
    link = page.get_by_label(LINK_LABEL).input_value()
    assert link == f"{url}/?controller=none&kf=0.001"
    assert page.evaluate("navigator.clipboard.readText()") == link
    # something else, then the copied link reopens the same settings
    page.goto(f"{url}/?lesson=2&force-x=-30", timeout=TIMEOUT * 1000)
    wait_for(lambda: simulated(lab).force_x == -30.0, what="another scenario")
    page.goto(link, timeout=TIMEOUT * 1000)
    wait_for(lambda: simulated(lab) == Scenario(controller="none", Kf=(0.001,)), what="the copied link's settings")
    assert shared(lab).commands.lesson is None
