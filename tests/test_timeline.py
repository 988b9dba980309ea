"""The live app's timeline without a browser: scrubbing shows exactly the recorded row, branching
keeps the original continuation as the twin, keys go through the panel's gate.

GUI values are set on the server side (`set_value`), which runs the callbacks a browser's change runs.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator

import numpy as np
import polling
import pytest
from live_app import capture, panel, presenter, shared

from app.sim.recorder import COLUMN_INDEX as C
from app.sim.scenario import Scenario
from app.ui.panel.panels import set_value
from app.ui.panel.seat import Seat
from app.ui.run.timeline import ORIGINAL
from app.ui.server import AppServer

wait_for = functools.partial(polling.wait_for, timeout=10.0)


@pytest.fixture
def lab() -> Iterator[AppServer]:
    server = AppServer(Scenario(force="square", force_period=2.0), port=0, lessons=[], wait_for_client=False).start()
    try:
        yield server
    finally:
        server.stop()


def test_scrub_shows_exactly_the_recorded_row(lab: AppServer, monkeypatch: pytest.MonkeyPatch) -> None:
    session, seat = shared(lab), panel(lab)
    wait_for(lambda: session.runner.snapshot.t > 1.5, what="t > 1.5 s")
    seen = capture(session, monkeypatch)
    set_value(seat.timeline.slider, 0.73)  # a drag to 0.73 s
    assert session.runner.paused and session.commands.timeline.cursor == pytest.approx(0.73)
    wait_for(lambda: session.runner.snapshot.paused, what="paused")
    row = session.runner.sim.recorder.at(0.73)
    assert row is not None and row[0] == pytest.approx(0.73)
    session.render()
    assert np.array_equal(seen["snap"].row, row) and seen["snap"].t == row[0]  # the row itself, bit for bit
    assert np.array_equal(seen["rows"][-1], row) and seen["rows"][0, 0] == 0.0  # the charts end there
    assert seat.timeline.resume.visible and "viewing t = 0.73 s" in seat.timeline.readout.content
    # One log step either way with the arrow keys.
    seat.keys["left"](None)
    assert session.commands.timeline.cursor == pytest.approx(0.72)
    seat.keys["right"](None)
    seat.keys["right"](None)
    assert session.commands.timeline.cursor == pytest.approx(0.74)
    # Play drops the cursor once the run goes again: the views show the present.
    t_paused = session.runner.snapshot.t
    seat.keys["space"](None)
    wait_for(lambda: session.runner.snapshot.t > t_paused + 0.05, what="running again")
    session.render()
    assert session.commands.timeline.cursor is None and seen["snap"].t > t_paused


def test_resume_from_here_branches_and_keeps_the_original(lab: AppServer, monkeypatch: pytest.MonkeyPatch) -> None:
    session, seat = shared(lab), panel(lab)
    wait_for(lambda: session.runner.snapshot.t > 2.0, what="t > 2 s")
    set_value(seat.timeline.slider, 1.0)
    wait_for(lambda: session.runner.snapshot.paused, what="paused")
    t_present = session.runner.snapshot.t
    original = session.runner.sim.recorder.array()
    set_value(seat.panels.Kf.handle, -4.0)  # K_f = 1e-4 for the branch
    set_value(seat.timeline.resume, True)  # a click
    wait_for(lambda: session.runner.snapshot.t < t_present - 0.5 and not session.runner.snapshot.paused, what="branch")
    ghost = session.commands.timeline.ghost
    assert ghost is not None and ghost.branched_at == pytest.approx(1.0)
    after = original[original[:, 0] > 1.0 + 1e-9]
    assert np.array_equal(ghost.rows.array(), after)  # the original continuation, kept whole
    wait_for(lambda: session.runner.snapshot.t > 1.3, what="the branch runs")
    seen = capture(session, monkeypatch)
    session.render()
    twin = seen["snap"].twin
    assert twin is not None and twin.controller == ORIGINAL
    expected = ghost.rows.at(seen["snap"].t)
    assert expected is not None and np.array_equal(twin.row, expected)  # the twin is drawn as the original was
    assert seen["twin_rows"] is not None and session.plots.compare.visible
    f_hat = seen["snap"].row[C["f_x_est"]]
    assert f_hat != twin.row[C["f_x_est"]]  # another K_f: another F̂
    # Reset ends the comparison with the original.
    seat.keys["r"](None)
    wait_for(lambda: session.runner.snapshot.t < 0.5, what="reset")
    session.render()
    assert session.commands.timeline.ghost is None and seen["snap"].twin is None


def test_resume_with_unchanged_settings_draws_no_twin_on_the_robot(
    lab: AppServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The branch replays the original exactly: a twin there would only tint the robot."""
    session, seat = shared(lab), panel(lab)
    wait_for(lambda: session.runner.snapshot.t > 2.0, what="t > 2 s")
    set_value(seat.timeline.slider, 1.0)
    wait_for(lambda: session.runner.snapshot.paused, what="paused")
    t_present = session.runner.snapshot.t
    set_value(seat.timeline.resume, True)
    wait_for(lambda: session.runner.snapshot.t < t_present - 0.5 and not session.runner.snapshot.paused, what="branch")
    assert session.commands.timeline.ghost is not None  # the original is kept, in case settings change
    wait_for(lambda: session.runner.snapshot.t > 1.3, what="the branch runs")
    seen = capture(session, monkeypatch)
    session.render()
    assert seen["snap"].twin is None


def test_a_locked_viewers_keys_and_timeline_do_nothing() -> None:
    lab = AppServer(Scenario(), port=0, lessons=[], wait_for_client=False, mode="presenter").start()
    try:
        session = shared(lab)
        gui = session.target.gui
        seat = Seat(gui, session.commands, [], passcode=presenter(lab).lock)
        wait_for(lambda: session.runner.snapshot.t > 0.5, what="t > 0.5 s")
        for key in ("space", "r", "left"):
            seat.keys[key](None)
        set_value(seat.timeline.slider, 0.2)
        assert not session.runner.paused and session.commands.timeline.cursor is None
        assert seat.timeline.slider.disabled and seat.timeline.resume.disabled
        follow = seat.panels.follow.value
        seat.keys["f"](None)  # a view key, like the follow checkbox itself
        assert seat.panels.follow.value != follow
    finally:
        lab.stop()
