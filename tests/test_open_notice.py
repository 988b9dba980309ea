"""Open mode: a browser joining a run already going is told the run is shared and where Reset is."""

from __future__ import annotations

import functools
import time

import polling
from live_app import shared
from viser_wire import WireClient, WireSwarm

from app.sim.scenario import Scenario
from app.ui.modes.open_notice import LONE, MID_RUN_SECONDS, shared_run_notice
from app.ui.server import AppServer, Rates

TEST_RATES = Rates(scene=15.0, camera=5.0, plots=4.0, paths=1.0, status=4.0)
wait_for = functools.partial(polling.wait_for, timeout=20.0)


def test_the_notice_names_the_others_the_time_and_reset() -> None:
    assert shared_run_notice(0, 0.0) is None  # the first browser, at the start: nothing to say
    assert shared_run_notice(0, MID_RUN_SECONDS - 0.01) is None
    title, body = shared_run_notice(1, 0.0) or ("", "")
    assert title == "This run is shared" and "1 other browser is" in body and "Reset (Run tab" in body
    _, body = shared_run_notice(3, 42.04) or ("", "")
    assert "3 other browsers are" in body and "it had run 42.0 s" in body
    _, body = shared_run_notice(0, 12.0) or ("", "")
    assert body.startswith(LONE) and "for everyone" in body


def _connected(lab: AppServer, swarm: WireSwarm) -> WireClient:
    (c,) = swarm.connect(lab.urls()[0], 1)
    wait_for(lambda: lab.clients() and c.types["GuiMarkdownMessage"] > 0, what="the panel on a client")
    return c


def _shared(c: WireClient) -> list[dict[str, object]]:
    return [n for n in c.notifications if n.get("title") == "This run is shared"]


def test_a_second_visitor_mid_run_is_told_and_the_first_is_not(swarm: WireSwarm) -> None:
    lab = AppServer(Scenario(), port=0, lessons=[], rates=TEST_RATES, mode="open").start()
    try:
        first = _connected(lab, swarm)
        wait_for(lambda: shared(lab).runner.snapshot.t > 1.5, what="1.5 s of simulation")
        second = _connected(lab, swarm)
        notice = wait_for(lambda: next(iter(_shared(second)), None), what="the notice on the second browser")
        assert "1 other browser is" in str(notice["body"]) and "Reset" in str(notice["body"])
        assert notice["with_close_button"] and notice["auto_close_seconds"]
        time.sleep(0.5)  # the first browser's frames keep coming: still no notice for it
        assert _shared(first) == []
        # the first leaves; a lone newcomer to the run going on is told too
        swarm.disconnect([first, second])
        wait_for(lambda: not lab.clients(), what="both browsers gone")
        third = _connected(lab, swarm)
        notice = wait_for(lambda: next(iter(_shared(third)), None), what="the notice on a lone newcomer")
        assert str(notice["body"]).startswith(LONE)
    finally:
        lab.stop()


def test_presenter_viewers_get_no_shared_run_notice(swarm: WireSwarm) -> None:
    lab = AppServer(Scenario(), port=0, lessons=[], rates=TEST_RATES, mode="presenter", passcode="4321").start()
    try:
        _connected(lab, swarm)
        wait_for(lambda: shared(lab).runner.snapshot.t > 1.5, what="1.5 s of simulation")
        viewer = _connected(lab, swarm)
        wait_for(lambda: "Watching the teacher" in viewer.shown_text(), what="the viewer's banner")
        time.sleep(0.5)
        assert _shared(viewer) == []  # presenter viewers are told by their locked banner instead
    finally:
        lab.stop()
