"""A page that reloads gets its own run back by the seat token the server gave its tab (app.ui.page.seat_token).

Raw websocket clients play the page script: they report a token (or none) through the page channel,
as `app.ui.page.page_script` does, and read the token the server gives them from its HTML widget.
"""

from __future__ import annotations

import functools
import re
import time

import polling
import pytest
from live_app import lab_mode, shared
from viser_wire import WireClient, WireSwarm

from app.sim.scenario import Scenario
from app.ui.modes.open_notice import HELLO_SECONDS, MID_RUN_SECONDS
from app.ui.page.page_script import SEAT_KEY, parse_message
from app.ui.page.seat_token import HOLD_SECONDS, keep_token_html, new_token
from app.ui.panel.seat import LAB_BANNER
from app.ui.server import AppServer, Rates

TEST_RATES = Rates(scene=10.0, camera=2.0, plots=2.0, paths=0.5, status=4.0)
wait_for = functools.partial(polling.wait_for, timeout=20.0)
_KEPT = re.compile(r"sessionStorage\.setItem\('" + SEAT_KEY + r"', '([A-Za-z0-9_-]+)'\)")


def test_the_lab_banner_says_how_long_a_seat_is_held() -> None:
    assert f"within {HOLD_SECONDS / 60:g} minutes" in LAB_BANNER


def test_tokens_are_fresh_and_only_plain_tokens_pass() -> None:
    tokens = {new_token() for _ in range(200)}
    assert len(tokens) == 200 and all(len(t) == 32 for t in tokens)
    token = next(iter(tokens))
    assert parse_message(f"seat:{token}|1") == ("seat", token)
    assert parse_message("seat:|1") == ("seat", "")
    for bad in ("seat:../../etc|1", "seat:a'b|1", "seat:short|1", f"seat:{token}x{'y' * 64}|1", f"seat:{token}"):
        assert parse_message(bad) is None, bad
    assert token in keep_token_html(token)
    for bad in ("", "a'); alert(1); ('", "x y", "ü" * 20):
        with pytest.raises(ValueError):
            keep_token_html(bad)


def _page(swarm: WireSwarm, app: AppServer) -> WireClient:
    (c,) = swarm.connect(app.urls()[0], 1)
    wait_for(lambda: c.has("page") and c.has("F_x [N]"), what="the panel and its page channel")
    return c


def _hello(swarm: WireSwarm, c: WireClient, token: str) -> str:
    """Report `token` as the page script does; returns the token the server then gives the page."""
    swarm.set_value(c, c.find("page"), f"seat:{token}|1")
    return str(wait_for(lambda: _given(c), what="the seat token given to the page"))


def _given(c: WireClient) -> str | None:
    for m in list(c.widgets.values()):
        hit = _KEPT.search(str(m["props"].get("content", "")))
        if hit:
            return hit.group(1)
    return None


def test_a_reloaded_lab_page_gets_its_run_back_and_forged_tokens_get_nothing(swarm: WireSwarm) -> None:
    app = AppServer(Scenario(), port=0, lessons=[], rates=TEST_RATES, mode="lab").start()
    mode = lab_mode(app)
    try:
        first = _page(swarm, app)
        token = _hello(swarm, first, "")
        swarm.set_value(first, first.find("F_x [N]"), 33.0)
        swarm.set_value(first, first.find(NAME := "your name"), "Ada")
        session = mode.by_client[next(iter(app.clients()))]
        wait_for(lambda: session.commands.scenario.force_x == 33.0 and session.runner.snapshot.t > 1.0, what="1 s")
        number = mode.roll.connected()[0].number
        swarm.disconnect([first])
        wait_for(lambda: len(mode.holds) == 1 and not app.clients(), what="the seat held")
        t_left = session.runner.snapshot.t

        forged = _page(swarm, app)  # a stranger's made-up token: a run of its own, a token of its own
        assert _hello(swarm, forged, new_token()) != token and len(mode.holds) == 1
        wait_for(lambda: "no longer on the server" in forged.shown_text(), what="the page told its run is gone")
        assert "no longer on the server" not in first.shown_text()  # a first visit is not told anything

        back = _page(swarm, app)  # the same tab, reloaded
        assert _hello(swarm, back, token) == token
        cid = max(app.clients())
        wait_for(lambda: mode.by_client[cid].runner is session.runner, what="the held run adopted")
        mine = mode.by_client[cid]
        assert mine.commands.scenario.force_x == 33.0 and mine.runner.snapshot.t >= t_left
        wait_for(lambda: back.values.get(back.find("F_x [N]")) == 33.0, what="its F_x shown again")
        wait_for(lambda: back.values.get(back.find(NAME)) == "Ada", what="its name shown again")
        wait_for(lambda: mine.runner.snapshot.t > t_left + 0.5, what="the run going on")
        record = mode.roll.get(cid)
        assert record is not None and (record.number, record.name) == (number, "Ada")  # the same student
        assert len(mode.roll.connected()) == 2 and len({r.number for r in mode.roll.connected()}) == 2
        assert "welcome back" in back.shown_text()

        twin = _page(swarm, app)  # a second tab that copied the token while its seat is connected
        assert _hello(swarm, twin, token) != token
        time.sleep(0.5)  # what the server sends with the token has arrived by then
        assert "no longer on the server" not in twin.shown_text()  # that run is connected, not gone
        assert mode.by_client[cid].runner is session.runner
        assert mode.by_client[max(app.clients())].runner is not session.runner
        assert len(mode.holds) == 0
    finally:
        app.stop()


def test_a_held_lab_seat_is_freed_after_its_hold(swarm: WireSwarm) -> None:
    app = AppServer(Scenario(), port=0, lessons=[], rates=TEST_RATES, mode="lab").start()
    mode = lab_mode(app)
    mode.holds.seconds = 0.5
    try:
        first = _page(swarm, app)
        token = _hello(swarm, first, "")
        runner = mode.by_client[next(iter(app.clients()))].runner
        swarm.disconnect([first])
        wait_for(lambda: not app.clients() and len(mode.holds) == 0 and runner._halt.is_set(), what="the hold over")
        late = _page(swarm, app)
        assert _hello(swarm, late, token) != token  # too late: a run of its own, and told so
        wait_for(lambda: "no longer on the server" in late.shown_text(), what="why the run starts anew")
        assert mode.by_client[max(app.clients())].runner is not runner
    finally:
        app.stop()


def test_open_mode_does_not_tell_a_lone_reloaded_page_the_run_was_going(swarm: WireSwarm) -> None:
    app = AppServer(Scenario(), port=0, lessons=[], rates=TEST_RATES, mode="open").start()
    try:
        first = _page(swarm, app)
        token = _hello(swarm, first, "")
        wait_for(lambda: shared(app).runner.snapshot.t > MID_RUN_SECONDS + 0.5, what="the run going")
        swarm.disconnect([first])
        wait_for(lambda: not app.clients(), what="the page gone")
        back = _page(swarm, app)
        assert _hello(swarm, back, token) == token
        time.sleep(HELLO_SECONDS + 0.5)  # past the wait for its token: no notice came
        assert not any(n.get("title") == "This run is shared" for n in back.notifications)
        swarm.disconnect([back])
        wait_for(lambda: not app.clients(), what="the page gone again")
        other = _page(swarm, app)  # another tab, alone: told at once when its page says it is no reload
        _hello(swarm, other, "")
        wait_for(lambda: any(n.get("title") == "This run is shared" for n in other.notifications), what="the notice")
    finally:
        app.stop()


def test_the_class_view_shows_a_reloaded_student_as_the_same_seat(swarm: WireSwarm) -> None:
    from test_class_view import table, table_rows, unlock

    app = AppServer(Scenario(), port=0, lessons=[], rates=TEST_RATES, mode="lab", passcode="2718").start()
    try:
        teacher = _page(swarm, app)
        unlock(swarm, teacher, "2718")
        student = _page(swarm, app)
        token = _hello(swarm, student, "")
        swarm.set_value(student, student.find("your name"), "Ada")
        wait_for(lambda: "Ada" in table(teacher) and len(table_rows(teacher)) == 2, what="Ada's row")
        (row,) = [r for r in table_rows(teacher) if "Ada" in r]
        swarm.disconnect([student])
        wait_for(lambda: not any("Ada" in r for r in table_rows(teacher)), what="Ada's seat away")
        back = _page(swarm, app)
        assert _hello(swarm, back, token) == token
        wait_for(lambda: any("Ada" in r for r in table_rows(teacher)), what="Ada back")
        rows = table_rows(teacher)
        (again,) = [r for r in rows if "Ada" in r]
        assert len(rows) == 2 and again.split("|")[1] == row.split("|")[1]  # the same seat number, no new seat
    finally:
        app.stop()
