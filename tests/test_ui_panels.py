"""The control panel without a browser (issue 11): value boxes of the log sliders (A3), after a stop
(A9), Next on the last lesson and the score's place (A10), glyphs the fonts have and labelled inputs
(A11). Widget values are set on the server side, which runs the callbacks a browser's change runs."""

from __future__ import annotations

import functools
import math
import shutil
import subprocess
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import polling
import pytest
from live_app import panel, shared

from app.lesson import Lesson, Verdict
from app.sim.scenario import Scenario
from app.sim.simulation import StopReason
from app.ui.page.page import page_extras
from app.ui.panel.panel_text import SCENE_LEGEND
from app.ui.panel.panels import set_value
from app.ui.panel.status import status_markdown
from app.ui.server import AppServer
from app.ui.widgets import parse_number

wait_for = functools.partial(polling.wait_for, timeout=10.0)


def lesson(number: int) -> Lesson:
    return Lesson(
        number=number,
        slug=f"l{number}",
        title=f"Lesson {number}",
        text="Some text.",
        scenario=Scenario(),
        claim="-",
        check=lambda: Verdict(True, {}, "ok"),
    )


@pytest.fixture
def lab() -> Iterator[AppServer]:
    server = AppServer(Scenario(), port=0, lessons=[lesson(1), lesson(2)], wait_for_client=False).start()
    try:
        yield server
    finally:
        server.stop()


@pytest.mark.parametrize(
    ("text", "value"),
    [("0.001", 1e-3), ("1e-3", 1e-3), ("1E-3", 1e-3), (" 5e-3 ", 5e-3), ("10^-3", 1e-3), ("10**-4", 1e-4),
     ("5·10⁻³", 5e-3), ("10⁻⁴", 1e-4), ("−2", -2.0), ("3000", 3000.0), ("0,5", 0.5)],
)  # fmt: skip
def test_parse_number_reads_what_people_type(text: str, value: float) -> None:
    parsed = parse_number(text)
    assert parsed is not None and math.isclose(parsed, value, rel_tol=1e-12)


@pytest.mark.parametrize("text", ["", "abc", "1e", "nan", "inf", "1e999", "10^", "1" * 50])
def test_parse_number_refuses_what_is_not_a_finite_number(text: str) -> None:
    assert parse_number(text) is None


def type_value(slider: Any, text: str) -> None:
    set_value(slider.box, text)
    slider.form.submit()  # what Enter in the box does


def kf_is(lab: AppServer, expected: float) -> bool:
    return bool(np.allclose(shared(lab).runner.query(lambda s: s.law.Kf), expected, rtol=1e-12))


def test_the_value_box_takes_the_value_itself(lab: AppServer) -> None:
    Kf = panel(lab).panels.Kf
    assert Kf.box.value == "0.005"  # the value, not log10 of it (-2.3)
    for text in ("0.001", "1e-4"):
        type_value(Kf, text)
        expected = float(text)
        wait_for(functools.partial(kf_is, lab, expected), what=text)
        assert Kf.value == expected and Kf.handle.value == pytest.approx(math.log10(expected))
        assert Kf.box.value == text.replace("1e-4", "0.0001")
    set_value(Kf.handle, -2.0)  # the slider writes the value into the box
    assert Kf.box.value == "0.01"


@pytest.mark.parametrize("text", ["1e-9", "0.5", "abc"])
def test_a_value_out_of_range_is_refused_with_a_notice_not_clamped(lab: AppServer, text: str) -> None:
    Kf = panel(lab).panels.Kf
    type_value(Kf, "0.002")
    wait_for(lambda: np.allclose(shared(lab).runner.query(lambda s: s.law.Kf), 0.002), what="K_f = 0.002")
    type_value(Kf, text)
    assert Kf.box.value == "0.002" and Kf.value == 0.002  # restored, not 1e-8 or 0.1
    assert np.allclose(shared(lab).runner.query(lambda s: s.law.Kf), 0.002)
    notice = shared(lab).commands.notice or ""
    assert "K_f" in notice and ("refused" in notice or "not a number" in notice)


def rendered(lab: AppServer) -> bool:
    lab.render_loop.round(time.monotonic())  # the status line is due every 1/Rates.status s
    return True


def test_after_a_stop_play_is_disabled_and_one_reset_shows(lab: AppServer) -> None:
    p = panel(lab).panels
    lab.render_loop.round(time.monotonic())
    assert not p.play.disabled and p.reset.visible and not p.reset_now.visible
    shared(lab).runner.query(lambda s: setattr(s, "stop", StopReason("diverged", s.t, "blew up")))
    wait_for(lambda: shared(lab).runner.snapshot.stop is not None, what="the stop in the snapshot")
    wait_for(lambda: rendered(lab) and p.play.disabled, what="Play disabled")
    assert p.step.disabled
    assert p.reset_now.visible and not p.reset.visible  # one Reset: the red one under the status line
    shared(lab).commands.reset()
    wait_for(lambda: rendered(lab) and not p.play.disabled, what="Play enabled after Reset")
    assert p.reset.visible and not p.reset_now.visible


def test_next_on_the_last_lesson_stays_and_keeps_the_run(lab: AppServer) -> None:
    view = panel(lab).lessons
    view.choose("l2")
    wait_for(lambda: shared(lab).runner.snapshot.t > 0.5, what="the lesson running")
    generation = shared(lab).runner.snapshot.generation
    view.go(+1)
    assert view.current is not None and view.current.slug == "l2"
    assert shared(lab).runner.snapshot.generation == generation, "Next on the last lesson restarted it"
    assert "last lesson" in (shared(lab).commands.notice or "")


def test_the_challenge_score_sits_above_the_lesson_text(lab: AppServer) -> None:
    view = panel(lab).lessons
    assert view.score.order < view.text.order


def _font_has(char: str) -> bool:
    out = subprocess.run(["fc-list", f":charset={ord(char):x}", "family"], capture_output=True, text=True)
    return bool(out.stdout.strip())


@pytest.mark.skipif(shutil.which("fc-list") is None, reason="fontconfig's fc-list is not installed")
def test_status_glyphs_are_in_debians_fonts() -> None:
    from app.ui.run.sim_thread import SimThread

    runner = SimThread(Scenario())
    snap = runner.snapshot
    limits = runner.sim.robot.arm_limits
    runner.sim.stop = StopReason("diverged", 0.0, "x")
    texts = [
        status_markdown(snap, limits, "n"),
        status_markdown(runner._make_snapshot(0.0), limits, "n", notice_icon="ℹ️"),
        SCENE_LEGEND,
    ]
    runner.paused = True
    texts.append(status_markdown(runner._make_snapshot(0.0), limits))
    missing = {c for text in texts for c in text if ord(c) > 0x7F and c != "\ufe0f" and not _font_has(c)}
    assert not missing, f"glyphs no installed font draws: {sorted(missing)}"


def test_page_extras_are_constant_html_with_the_css_given() -> None:
    html = page_extras(css=['[id="a"] + .x { display: none; }'])
    assert html.startswith("<style>") and '[id="a"] + .x { display: none; }</style><img src="data:,"' in html
    assert "onerror=" in html and '"' not in html.split('onerror="', 1)[1].rstrip('">')
