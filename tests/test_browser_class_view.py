"""The teacher's Class tab in a real browser (Debian Chromium on SwiftShader) among 10 raw websocket students.

The teacher opens the page, types the passcode in *Teacher: open the class view*, and reads the
Class tab: one row per seat, a student's name as typed (literally), a diverged student stopped with
its reason, the chart of every seat's ‖e_ee‖. Set MM_LAB_SCREENSHOT_DIR=docs to keep class.png.
"""

from __future__ import annotations

import functools
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import polling
import pytest
from chromium import launch_chromium, platform_centroid, require_chromium
from live_app import lab_mode
from viser_wire import WireSwarm

from app.sim.scenario import Scenario
from app.ui.modes.class_view import NO_SPOTLIGHT
from app.ui.server import AppServer, Rates
from app.ui.widgets import set_value

pytestmark = pytest.mark.browser

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

TIMEOUT = 40.0  # [s]
RATES = Rates(scene=8.0, camera=2.0, plots=1.0, paths=0.5, status=2.0)
SHOTS = os.environ.get("MM_LAB_SCREENSHOT_DIR")
wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.1)


def _spotlight_moves_the_students_robot(page: Any, lab: AppServer, student: Any) -> None:
    """The teacher's own run paused under a still camera: Grace's robot, spotlit, moves on the canvas."""
    mode = lab_mode(lab)
    (cid,) = mode.teachers
    own = mode.by_client[cid]
    record = next(r for r in mode.roll.connected() if r.name == "Grace")
    theirs = record.session
    for seat in own.seats:  # a still camera: what moves on the canvas is the robot
        set_value(seat.panels.follow, False)  # type: ignore[attr-defined]  # a lab seat is a Seat
    own.runner.paused = True
    time.sleep(1.5)  # the last frames of the teacher's own run drawn
    still = platform_centroid(page, TIMEOUT)
    time.sleep(1.5)
    assert np.linalg.norm(platform_centroid(page, TIMEOUT) - still) < 3.0, "the teacher's paused robot moved"
    page.get_by_role("tab", name="Class").click(timeout=TIMEOUT * 1000, force=True)
    page.get_by_label("spotlight", exact=True).click(timeout=TIMEOUT * 1000, force=True)
    page.get_by_role("option", name=f"{record.number}. Grace", exact=True).click(timeout=TIMEOUT * 1000)
    wait_for(lambda: own.spotlight is theirs, what="the spotlight on the student")
    wait_for(lambda: any(n.get("title") == "Spotlight" for n in student.notifications), what="the student's notice")
    time.sleep(1.0)  # the jump to the student's robot drawn
    first = platform_centroid(page, TIMEOUT)
    wait_for(
        lambda: np.linalg.norm(platform_centroid(page, TIMEOUT) - first) > 30.0,
        what="the spotlit student's robot moving on the teacher's canvas",
    )
    assert own.runner.paused and not theirs.runner.paused  # read only: the teacher's run stayed paused
    page.get_by_label("spotlight", exact=True).click(timeout=TIMEOUT * 1000, force=True)
    page.get_by_role("option", name=NO_SPOTLIGHT, exact=True).click(timeout=TIMEOUT * 1000)
    wait_for(lambda: own.spotlight is None, what="the teacher's own run back")
    own.runner.paused = False


def test_teacher_reads_the_class_tab(swarm: WireSwarm, tmp_path: Path) -> None:
    lab = AppServer(Scenario(), port=0, lessons=[], mode="lab", passcode="2718", rates=RATES).start()
    errors: list[str] = []
    mode = lab_mode(lab)
    with playwright_api.sync_playwright() as pw:
        browser: Any = launch_chromium(pw)
        context = browser.new_context(viewport={"width": 1600, "height": 1000})
        page = context.new_page()
        page.on("pageerror", lambda exc: errors.append(f"pageerror: {exc}"))
        outside: list[str] = []
        local = (lab.urls()[0], "blob:" + lab.urls()[0], "data:")
        page.on("request", lambda r: None if r.url.startswith(local) else outside.append(r.url))
        try:
            page.goto(lab.urls()[0], timeout=TIMEOUT * 1000)
            # force: on a loaded machine the live panel below keeps the folder from counting as "stable"
            page.get_by_text("Teacher: open the class view").first.click(timeout=TIMEOUT * 1000, force=True)
            wait_for(lambda: len(mode.by_client) == 1, what="the teacher's seat")
            students = swarm.connect(lab.urls()[0], 10)
            for c in students:
                wait_for(functools.partial(c.has, "your name"), what="a student's panel")
            swarm.set_value(students[0], students[0].find("your name"), "Ada *Lovelace* <b>x</b>")
            swarm.set_value(students[1], students[1].find("your name"), "Grace")
            victim = students[2]
            k = next(u for u, m in victim.widgets.items() if str(m["props"].get("label", "")).startswith("K = "))
            swarm.set_value(victim, k, 4.0)  # K = 10000: diverges at once
            page.get_by_label("passcode", exact=True).fill("2718", timeout=TIMEOUT * 1000)
            page.get_by_role("button", name="Unlock").click(timeout=TIMEOUT * 1000, force=True)
            page.get_by_role("tab", name="Class").click(timeout=TIMEOUT * 1000, force=True)
            table = page.locator("table", has_text="idle [s]")  # not uPlot's legends
            rows = table.locator("tr")
            wait_for(lambda: rows.count() == 12, what="a header and 11 rows (10 students and the teacher)")
            body = page.locator("body").inner_text()
            assert "Ada *Lovelace* <b>x</b>" in body and "Grace" in body  # literal text, not markup
            wait_for(lambda: "■ stopped" in table.inner_text(), what="the diverged seat")
            assert "diverged" in table.inner_text()
            assert "1 stopped" in page.locator("body").inner_text()
            page.get_by_text("‖e_ee‖ of every seat").wait_for(timeout=TIMEOUT * 1000)
            page.wait_for_timeout(3000)  # the chart fills a few samples
            path = Path(SHOTS or tmp_path) / "class.png"
            path.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(path))
            assert path.stat().st_size > 50_000
            _spotlight_moves_the_students_robot(page, lab, students[1])
            swarm.disconnect(students[5:])
            wait_for(lambda: rows.count() == 7, what="the rows of the students who left gone")
            assert not errors, errors
            assert not outside, outside
        finally:
            context.close()
            browser.close()
            lab.stop()
