"""A lab on two processes in a real browser: the one URL sends a page on, and a reload stays with its run.

Debian Chromium on SwiftShader, driven by playwright. Two students open the lab's one URL: one is
served there, the other is sent on to process 1 (a 307 the browser follows), where its seat runs;
that student names themselves and reloads, and gets the same seat back from process 1 (the seat
token is kept per origin, and the reload goes to the address the page is at). Then process 1 is
killed: it is started again on its port, and the page reconnects there to a new seat. Set
MM_LAB_SCREENSHOT_DIR to keep the screenshot (hall.png).
"""

from __future__ import annotations

import functools
import os
import time
from pathlib import Path

import polling
import pytest
from chromium import input_for, launch_chromium, require_chromium, sim_time
from live_app import far_rows, lab_mode

from app.sim.scenario import Scenario
from app.ui.server import AppServer, Rates

pytestmark = pytest.mark.browser

playwright_api = pytest.importorskip("playwright.sync_api")
require_chromium()

VIEWPORT = {"width": 1280, "height": 720}
TIMEOUT = 60.0  # [s]
RATES = Rates(scene=10.0, camera=5.0, plots=3.0, paths=1.0, status=3.0)
wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.1)


def test_the_one_url_shares_pages_out_a_reload_stays_and_a_dead_process_comes_back() -> None:
    lab = AppServer(Scenario(), port=0, lessons=[], mode="lab", rates=RATES, processes=2).start()
    errors: list[str] = []
    try:
        assert lab.hall is not None
        port0, port1 = lab.hall.ports
        (room,) = lab.hall.rooms()
        url = f"http://127.0.0.1:{port0}/"
        with playwright_api.sync_playwright() as pw:
            browser = launch_chromium(pw)
            pages = []
            for _ in range(2):
                page = browser.new_context(viewport=VIEWPORT).new_page()
                page.on("pageerror", lambda exc: errors.append(f"pageerror: {exc}"))
                page.goto(url, timeout=TIMEOUT * 1000)
                page.get_by_text("Your own simulation").wait_for(timeout=TIMEOUT * 1000)
                pages.append(page)
                time.sleep(1.0)  # the door counts the first seat before the second page asks
            ports = sorted(int(p.url.split(":")[2].split("/")[0]) for p in pages)
            assert ports == sorted([port0, port1]), [p.url for p in pages]
            here, there = pages if f":{port0}/" in pages[0].url else pages[::-1]
            assert len(lab_mode(lab).roll.connected()) == 1
            wait_for(lambda: len(far_rows(room)) == 1, what="process 1's seat")
            name = input_for(there, "your name", TIMEOUT)
            name.fill("Ada", timeout=TIMEOUT * 1000)
            name.press("Enter", timeout=TIMEOUT * 1000)
            wait_for(lambda: [r.name for r in far_rows(room)] == ["Ada"], what="the name on process 1")
            (before,) = far_rows(room)
            wait_for(lambda: sim_time(there, TIMEOUT) > 1.0, what="its clock running")
            there.reload(timeout=TIMEOUT * 1000)
            there.get_by_text("welcome back").first.wait_for(timeout=TIMEOUT * 1000)
            assert f":{port1}/" in there.url  # the reload went to process 1, not through the door
            (after,) = far_rows(room)
            assert (after.number, after.name) == (before.number, "Ada") and after.t >= before.t
            assert sim_time(here, TIMEOUT) > 0.0  # the student served by process 0 runs on
            # process 1 dies (a crash, an out-of-memory kill): it is started again on its port and
            # the page, which keeps retrying its address, gets a new seat there; process 0's runs on
            t_here = sim_time(here, TIMEOUT)
            lab.hall.siblings[0].process.kill()
            wait_for(lambda: lab.hall is not None and lab.hall.restarts == 1, what="process 1 started again")
            (room,) = lab.hall.rooms()
            wait_for(lambda: len(far_rows(room)) == 1, what="the page's new seat on process 1")
            there.get_by_text("Your own simulation").first.wait_for(timeout=TIMEOUT * 1000)
            wait_for(lambda: sim_time(there, TIMEOUT) > 0.5, what="its new run going")
            assert f":{port1}/" in there.url and sim_time(here, TIMEOUT) > t_here
            shots = os.environ.get("MM_LAB_SCREENSHOT_DIR")
            if shots:
                Path(shots).mkdir(parents=True, exist_ok=True)
                there.screenshot(path=str(Path(shots) / "hall.png"))
            browser.close()
    finally:
        lab.stop()
    assert not errors, errors
