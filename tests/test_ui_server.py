"""The live app without a browser: server life cycle, GUI -> simulation, reset, lessons, drag spring.

GUI values are set on the server side (`set_value(handle, ...)`), which runs the same callbacks a
browser's change runs; the drag handle is dragged over the websocket (tests/viser_wire.py); the
simulation's state is read in its own thread with `runner.query`.
"""

from __future__ import annotations

import functools
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import types
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import polling
import pytest
from ctrl_c import ctrl_c_default
from live_app import panel, shared
from viser_wire import WireClient, WireSwarm

from app.errors import ConfigError
from app.lesson import Lesson, Verdict
from app.sim.forces import DragSpring
from app.sim.recorder import COLUMN_INDEX as C
from app.sim.scenario import Scenario
from app.sim.simulation import StopReason
from app.ui.panel import export
from app.ui.panel.panels import COMPARE_OFF, set_value
from app.ui.panel.seat import Seat
from app.ui.panel.status import status_markdown
from app.ui.run import sim_thread
from app.ui.run.sim_thread import SimThread
from app.ui.server import AppServer
from app.ui.session import Session
from app.ui.view.drag_handle import GRAB_RADIUS
from app.ui.view.plots import COMPARE_TITLE

ROOT = Path(__file__).resolve().parents[1]


wait_for = functools.partial(polling.wait_for, timeout=10.0)
#: The shared scene's grab ball (app.ui.view.scene.DragHandle).
HANDLE = "/drag_handle"


def demo_lesson(**changes: Any) -> Lesson:
    scenario = Scenario(controller="estimated", force="sine", Kf=(1e-2,), force_period=4.0).replace(**changes)
    return Lesson(
        number=7,
        slug="demo",
        title="A demo lesson",
        text="Watch **F̂** follow the sine.",
        scenario=scenario,
        claim="F̂ follows F.",
        check=lambda: Verdict(True, {}, "demo"),
    )


@pytest.fixture
def lab() -> Iterator[AppServer]:
    """A running app on a free port whose simulation runs without a browser."""
    server = AppServer(Scenario(), port=0, lessons=[demo_lesson()], wait_for_client=False).start()
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture
def session(lab: AppServer) -> Session:
    """The app's one simulation and its views."""
    return shared(lab)


@pytest.fixture
def seat(lab: AppServer) -> Seat:
    """The app's one panel (open mode)."""
    return panel(lab)


def test_start_serves_the_page_and_stop_frees_the_port() -> None:
    lab = AppServer(Scenario(), port=0, lessons=[]).start()
    try:
        port = lab.port
        assert port > 0
        assert lab.urls() == [f"http://127.0.0.1:{port}"]
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as response:
            assert response.status == 200
            assert b"<html" in response.read().lower()
    finally:
        t0 = time.monotonic()
        lab.stop()
        assert time.monotonic() - t0 < 3.0
    with socket.socket() as s:  # the port is free again
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))


def test_simulation_waits_for_a_browser() -> None:
    lab = AppServer(Scenario(), port=0, lessons=[]).start()
    try:
        time.sleep(0.3)
        assert shared(lab).runner.snapshot.t == 0.0  # nobody watching: the run starts when a page opens
    finally:
        lab.stop()


def test_runs_without_a_browser_when_told_not_to_wait(session: Session) -> None:
    """Simulated time goes on and its measured pace is published (how close to real time a loaded
    machine keeps it is a benchmark figure, benchmarks/bench_server.py, not a threshold here)."""
    wait_for(lambda: session.runner.snapshot.t > 0.5, what="t > 0.5 s")
    t0 = session.runner.snapshot.t
    snap = wait_for(lambda: (s := session.runner.snapshot).t > t0 + 1.0 and s.rtf > 0.0 and s, what="1 s more")
    assert snap.stop is None and not snap.paused


def test_paces_simulated_time_at_real_time_times_speed(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each tick integrates the wall time since the last one times the speed (on a fake wall clock)."""
    clock = [100.0]
    monkeypatch.setattr(sim_thread, "time", types.SimpleNamespace(perf_counter=lambda: clock[0]))
    runner = SimThread(Scenario())  # not started: the test ticks it

    def run(seconds: float) -> None:
        for _ in range(round(seconds / 0.01)):
            clock[0] += 0.01
            runner.tick_once()

    runner.tick_once()
    run(0.5)
    assert runner.snapshot.t == pytest.approx(0.5, abs=1e-9)
    assert runner.snapshot.rtf == pytest.approx(1.0, rel=1e-6)
    runner.speed = 2.0
    t = runner.snapshot.t
    run(1.5)  # longer than the 1 s over which the pace is measured
    assert runner.snapshot.t - t == pytest.approx(3.0, abs=1e-9)
    assert runner.snapshot.rtf == pytest.approx(2.0, rel=1e-6)
    runner.paused = True
    t = runner.snapshot.t
    run(0.5)
    assert runner.snapshot.t == t and runner.snapshot.rtf == 0.0


def test_gui_changes_reach_the_simulation(session: Session, seat: Seat) -> None:
    p = seat.panels
    set_value(p.Kf.handle, -2.0)  # log10 K_f
    wait_for(lambda: np.allclose(session.runner.query(lambda s: s.law.Kf), 1e-2), what="K_f = 1e-2 in the sim")
    assert p.Kf.handle.label == "K_f = 0.01"
    set_value(p.controller, "estimated")
    wait_for(lambda: session.runner.query(lambda s: not s.law.adapts), what="non-adaptive controller")
    set_value(p.force, "sine")
    wait_for(lambda: session.runner.query(lambda s: s.force.name) == "sine", what="sine force")
    set_value(p.payload, 2.0)
    wait_for(lambda: session.runner.query(lambda s: s.scenario.payload) == 2.0, what="payload")
    set_value(p.settings["sensor_bias"].handles[0], 10.0)
    wait_for(lambda: session.runner.query(lambda s: s.scenario.sensor_bias) == (10.0, 0.0), what="sensor bias")
    set_value(p.K.handle, math.log10(3000.0))  # lesson 8: a K too stiff for RK4 at dt = 1 ms
    wait_for(lambda: np.allclose(session.runner.query(lambda s: s.law.K), 3000.0, rtol=1e-3), what="K = 3000")
    set_value(p.speed, 2.0)
    assert session.runner.speed == 2.0
    assert session.commands.scenario.Kf == (1e-2,) and session.commands.scenario.controller == "estimated"


def test_compare_runs_a_twin_under_another_controller(session: Session, seat: Seat) -> None:
    """'compare with' restarts both runs; the twin feels the same force, is drawn, plotted and reported."""
    wait_for(lambda: session.runner.snapshot.t > 1.0, what="t > 1 s")
    set_value(seat.panels.compare, "none")
    wait_for(lambda: session.runner.snapshot.twin is not None, what="the twin")
    assert session.runner.snapshot.t < 1.0  # restarted with the twin
    snap = wait_for(lambda: (s := session.runner.snapshot).t > 4.0 and s, what="t > 4 s")
    twin = snap.twin
    assert twin is not None and twin.controller == "none" and twin.stop is None
    assert twin.row[0] == snap.row[0]  # lockstep
    assert twin.row[C["f_x"]] == snap.row[C["f_x"]] == 50.0 and twin.row[C["f_x_hat"]] == 0.0
    e_twin = math.hypot(twin.row[C["e_x_ee"]], twin.row[C["e_y_ee"]])
    e_run = math.hypot(snap.row[C["e_x_ee"]], snap.row[C["e_y_ee"]])
    assert e_twin > 0.2 > 0.02 > e_run  # F/(ΛK) = 0.27 m without compensation; Theorem 3 rejects it
    session.render()  # no browser here, so no render loop: one frame by hand (plots and status due)
    assert session.scene.twin is not None and session.scene.twin.visible and session.plots.compare.visible
    assert session.plots.compare.title == COMPARE_TITLE  # never changed: the page's x axis would stop following
    t, mine, theirs = session.plots.compare.data
    assert t[-1] > 4.0 and theirs[-1] > 200.0 > 20.0 > mine[-1]  # [mm]
    assert "Twin (none" in seat.panels.status.content and "this run (adaptive)" in seat.panels.status.content
    set_value(seat.panels.controller, "estimated")  # a live change of controller reaches the run, not the twin
    wait_for(lambda: session.runner.snapshot.scenario.controller == "estimated", what="controller changed")
    twin = session.runner.snapshot.twin
    assert twin is not None and twin.controller == "none"
    # every other live change reaches both: a gain, the force
    set_value(seat.panels.K.handle, 2.5)
    set_value(seat.panels.force, "sine")
    runner = session.runner

    def run_and_twin(sim: Any) -> tuple[Any, ...]:  # in the sim thread: no step in between
        twin = runner.twin
        assert twin is not None
        return sim.law.K[0], sim.force.name, sim.t, twin.law.K[0], twin.force.name, twin.t

    K, force, t, K_twin, force_twin, t_twin = runner.query(run_and_twin)
    assert K == K_twin == pytest.approx(10**2.5) and force == force_twin == "sine" and t == t_twin
    set_value(seat.panels.reset, True)  # Reset restarts both
    wait_for(lambda: runner.snapshot.t < 0.5 and runner.snapshot.twin is not None, what="reset")
    _, _, t, _, _, t_twin = runner.query(run_and_twin)
    assert t == t_twin < 0.5
    set_value(seat.lessons.choice, "7. A demo lesson")  # a lesson load restarts both, the twin keeps its controller
    wait_for(lambda: runner.snapshot.scenario == demo_lesson().scenario, what="the lesson")
    K, force, t, K_twin, force_twin, t_twin = runner.query(run_and_twin)
    assert force == force_twin == "sine" and t == t_twin < 0.5
    twin = runner.snapshot.twin
    assert twin is not None and twin.controller == "none"
    run, twin_run = (
        export.live_recording(runner, session.commands.scenario),
        export.twin_recording(runner, session.commands.scenario),
    )
    assert twin_run is not None and twin_run.scenario["controller"] == "none"
    assert twin_run.scenario["force"] == run.scenario["force"] and "comparison twin" in twin_run.message
    png = export.figure_bytes(run, twin_run)  # the two side by side, like the paper's Fig. 3
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 50_000
    set_value(seat.panels.compare, COMPARE_OFF)
    wait_for(lambda: session.runner.snapshot.twin is None, what="the twin gone")
    session.render()
    assert session.scene.twin is not None and not session.scene.twin.visible and not session.plots.compare.visible


def test_compare_twin_feels_the_drag_force() -> None:
    """With the drag force, the spring pulls on the run's end-effector and the same force pushes the twin."""
    runner = SimThread(Scenario(force="drag", controller="estimated"))
    runner.compare("none")
    runner.paused = True
    runner.tick_once()
    runner.drag(np.array([1.0, 0.5]))
    runner.step(1.0)
    runner.tick_once()
    snap = runner.snapshot
    assert snap.twin is not None
    assert np.hypot(snap.row[C["f_x"]], snap.row[C["f_y"]]) > 1.0
    assert snap.twin.row[C["f_x"]] == snap.row[C["f_x"]] and snap.twin.row[C["f_y"]] == snap.row[C["f_y"]]
    assert snap.twin.row[C["f_x_hat"]] == 0.0 != snap.row[C["f_x_hat"]]


def test_compare_refuses_an_unknown_controller(session: Session) -> None:
    with pytest.raises(ConfigError, match="unknown controller 'pid'"):
        session.commands.set_compare("pid")
    assert session.commands.compare is None


def test_paper_defaults_button_restores_gains(session: Session, seat: Seat) -> None:
    set_value(seat.panels.K.handle, 1.5)
    wait_for(lambda: session.commands.scenario.K == (10**1.5,), what="K changed")
    set_value(seat.panels.paper_gains, True)  # a click
    wait_for(lambda: np.allclose(session.runner.query(lambda s: s.law.K), 100.0), what="K = 100 again")
    assert seat.panels.K.handle.value == 2.0


def test_reset_and_pause(session: Session, seat: Seat) -> None:
    wait_for(lambda: session.runner.snapshot.t > 0.3, what="t > 0.3 s")
    generation = session.runner.snapshot.generation
    set_value(seat.panels.reset, True)
    wait_for(lambda: session.runner.snapshot.generation > generation, what="reset")
    assert session.runner.snapshot.t < 0.3
    set_value(seat.panels.play, True)  # pause
    wait_for(lambda: session.runner.snapshot.paused, what="paused")
    t = session.runner.snapshot.t
    set_value(seat.panels.step, True)
    wait_for(lambda: session.runner.snapshot.t >= t + 0.099, what="one 0.1 s step")
    time.sleep(0.2)
    assert session.runner.snapshot.t == pytest.approx(t + 0.1, abs=1e-9)


def test_choosing_a_lesson_loads_its_scenario(session: Session, seat: Seat) -> None:
    lesson = seat.lessons.lessons[0]
    wait_for(lambda: session.runner.snapshot.t > 0.3, what="t > 0.3 s")
    assert seat.lessons.choice is not None
    set_value(seat.lessons.choice, "7. A demo lesson")
    wait_for(lambda: session.runner.snapshot.scenario == lesson.scenario, what="lesson scenario in the sim")
    assert session.runner.snapshot.t < 0.3  # update + reset
    assert session.commands.scenario == lesson.scenario
    assert seat.panels.controller.value == "estimated" and seat.panels.force.value == "sine"
    assert math.isclose(seat.panels.Kf.value, 1e-2, rel_tol=1e-6)
    assert "A demo lesson" in seat.lessons.text.content and "F̂ follows F." in seat.lessons.text.content
    set_value(seat.lessons.next, True)  # already the last lesson: stays
    assert seat.lessons.current is lesson


def test_lesson_at_startup_and_unknown_slug() -> None:
    lesson = demo_lesson()
    lab = AppServer(Scenario(), port=0, lessons=[lesson], lesson="demo").start()
    try:
        wait_for(lambda: shared(lab).runner.query(lambda s: s.scenario) == lesson.scenario, what="startup lesson")
    finally:
        lab.stop()
    with pytest.raises(ConfigError, match="demo"):
        AppServer(Scenario(), port=0, lessons=[lesson], lesson="nope").start()


def test_no_lessons_is_fine() -> None:
    lab = AppServer(Scenario(), port=0, lessons=[]).start()
    try:
        assert panel(lab).lessons.choice is None
        panel(lab).lessons.go(+1)  # nothing to go to, no error
    finally:
        lab.stop()


def test_bad_input_becomes_a_notice_not_a_crash(session: Session) -> None:
    session.commands.guard(session.commands.change)(dt=1.0)
    assert session.commands.notice is not None and "dt" in session.commands.notice
    bad = demo_lesson(q0=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))  # theta_2 = 0: singular
    session.commands.load(bad.scenario)
    wait_for(lambda: session.runner.snapshot.error, what="the sim thread's error")
    assert "not admissible" in str(session.runner.snapshot.error)
    session.commands.load(Scenario())
    wait_for(lambda: session.runner.snapshot.error is None and session.runner.snapshot.t > 0.1, what="running again")


def test_drag_applies_the_spring_force_and_release_zeroes_it() -> None:
    """Hold trajectory: the handle stays put and so does the end-effector's target. The drag arrives
    over the websocket, as a browser sends it (`WireClient.drag`)."""
    swarm = WireSwarm()
    try:
        with AppServer(Scenario(trajectory="hold"), port=0, lessons=[], wait_for_client=False) as lab:
            (client,) = swarm.connect(lab.urls()[0])
            wait_for(lambda: HANDLE in client.nodes, what="the drag handle on the client")
            _drag_and_release(lab, swarm, client)
    finally:
        swarm.close()


def _drag_and_release(lab: AppServer, swarm: WireSwarm, client: WireClient) -> None:
    session, seat = shared(lab), panel(lab)
    runner = session.runner
    wait_for(lambda: runner.snapshot.t > 1.0, what="t > 1 s")
    row, h = runner.snapshot.row, session.scene.ee_height
    # grabbed on the ball's near side, off the end-effector: the spring runs from there to the pointer
    grab = (float(row[C["x_ee"]]), float(row[C["y_ee"]]) - 0.8 * GRAB_RADIUS, h)
    swarm.drag(client, HANDLE, "start", grab)
    wait_for(lambda: seat.panels.force.value == "drag", what="the force menu to show drag")
    assert session.commands.scenario.force == "drag"
    wait_for(lambda: runner.query(lambda s: s.force.name) == "drag", what="drag force")
    swarm.drag(client, HANDLE, "move", (grab[0] + 0.3, grab[1], h))
    wait_for(lambda: runner.snapshot.drag_handle is not None, what="handle held")
    assert runner.snapshot.drag_offset == pytest.approx((0.0, -0.8 * GRAB_RADIUS), abs=0.02)
    # rows logged before the switch carry the scenario's own (50, 20) N: wait past them
    t_pull = runner.query(lambda s: s.t)
    wait_for(lambda: runner.snapshot.t > t_pull + 0.02 and runner.snapshot.row[C["f_x"]] > 20.0, what="spring force")
    snap = runner.snapshot
    anchor = snap.drag_handle
    assert anchor is not None and anchor == pytest.approx((grab[0] + 0.3, row[C["y_ee"]]), abs=0.03)
    # the row's force was set from the end-effector one log row earlier, so the law holds to a few N
    pull, p_ee = snap.row[[C["f_x"], C["f_y"]]], snap.row[[C["x_ee"], C["y_ee"]]]
    assert pull == pytest.approx(200.0 * (anchor - p_ee), abs=6.0)
    assert 20.0 < pull[0] <= 200.0 * 0.3 + 6.0
    wait_for(lambda: runner.snapshot.row[C["f_x_hat"]] > 0.7 * pull[0], what="F_hat_x following F_x")
    swarm.drag(client, HANDLE, "end")
    wait_for(lambda: abs(runner.snapshot.row[C["f_x"]]) < 1e-9, what="force released")


def test_render_once_without_a_browser(session: Session, seat: Seat) -> None:
    """The render loop's body runs on the real handles (it only needs a client to be worth it)."""
    wait_for(lambda: session.runner.snapshot.t > 0.3, what="t > 0.3 s")
    session.render()
    assert session.frames == 1 and session.plots.updates == 1
    assert "Running" in seat.panels.status.content
    assert seat.panels.sim_time.value > 0.0
    data = session.plots.handles[0].data
    assert len(data) == 5 and len(data[0]) > 10 and np.all(np.diff(data[0]) > 0)


def test_a_run_back_at_t0_clears_the_previous_runs_charts(session: Session, seat: Seat) -> None:
    """A file stopped at its first call after a reload has one row: the charts must not keep the old window."""
    wait_for(lambda: session.runner.snapshot.t > 0.3, what="t > 0.3 s")
    session.render()
    rows, _ = session.commands.timeline.view(session.runner.current()).windows(10.0)
    assert len(session.plots.handles[0].data[0]) > 10
    session.plots.update(rows[:1], session.runner.current().psi_true)
    for handle in session.plots.handles:
        assert not np.any(np.asarray(handle.data))


def test_spring_clips_to_F_max() -> None:
    spring = DragSpring(k_s=100.0, F_max=50.0)
    assert np.allclose(spring.force(np.array([0.1, 0.0]), np.zeros(2)), [10.0, 0.0])
    F = spring.force(np.array([3.0, 4.0]), np.zeros(2))
    assert np.allclose(F, [30.0, 40.0])


def test_status_line_says_why_it_stopped() -> None:
    runner = SimThread(Scenario(q0=(0.0, 0.0, math.pi / 2, 0.0, 0.0, math.pi / 4, -0.1)))
    snap = runner.snapshot
    text = status_markdown(snap, runner.sim.robot.arm_limits)
    assert "near-singular" in text and "det J_e" in text
    runner.sim.advance(1)
    runner.sim.stop = StopReason("diverged", 0.0, "blew <up>")
    stopped = runner._make_snapshot(0.0)
    text = status_markdown(stopped, runner.sim.robot.arm_limits, notice="a & b")
    assert "Stopped" in text and "Reset" in text and "blew &lt;up&gt;" in text and "a &amp; b" in text


def test_serve_command_stops_on_ctrl_c() -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        [sys.executable, "-m", "app", "serve", "--port", "0"],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=ctrl_c_default,
    )
    try:
        assert proc.stdout is not None
        lines = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            lines.append(line)
            if "Ctrl-C" in line or not line:
                break
        out = "".join(lines)
        assert "open http://127.0.0.1:" in out, out
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=10)
        assert time.monotonic() - t0 < 2.0
        assert rc == 0, proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()


def test_serve_reports_a_busy_port() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        busy = s.getsockname()[1]
        lab = AppServer(Scenario(), port=busy, lessons=[]).start()
        try:
            assert lab.port != busy  # viser moves to the next free port
        finally:
            lab.stop()


def test_challenge_lesson_shows_a_live_score() -> None:
    """Lesson 9's score (app.sim.challenge) appears in the Lessons tab and counts a push."""
    from app.lesson import discover_lessons

    lessons = [lesson for lesson in discover_lessons() if lesson.challenge_bound is not None]
    assert lessons, "lesson 9 defines a challenge bound"
    lab = AppServer(Scenario(), port=0, lessons=lessons, wait_for_client=False).start()
    try:
        view = panel(lab).lessons
        view.choose(lessons[0].slug)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and shared(lab).runner.snapshot.scenario.force != "drag":
            time.sleep(0.05)
        row = shared(lab).runner.snapshot.row
        ee = np.array([row[C["x_ee"]], row[C["y_ee"]]])
        shared(lab).runner.drag(ee + np.array([0.3, 0.0]))  # hold the handle 30 cm ahead: a spring push
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and "/100" not in view.score.content:
            shared(lab).render()
            time.sleep(0.1)
        assert "Score:" in view.score.content and "/100" in view.score.content
    finally:
        lab.stop()


def test_serve_prints_the_url_only_once_the_kernels_are_compiled(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Issue 11, A6: the first start compiles for 10-30 s; a URL printed before that opened a blank page."""
    import app.ui.server as server_module

    seen: list[str] = []

    def compile_kernels(robot: object = None) -> None:
        seen.append(capsys.readouterr().out)  # what was printed before the kernels were ready

    real_sleep = time.sleep

    def stop(seconds: float) -> None:
        if threading.current_thread() is not threading.main_thread():
            return real_sleep(seconds)  # viser's threads sleep too
        raise KeyboardInterrupt  # Ctrl-C in serve's wait loop

    monkeypatch.setattr(server_module, "warm_up", compile_kernels)
    monkeypatch.setattr(server_module.time, "sleep", stop)
    server_module.serve(Scenario(), port=0)
    assert seen == [""], f"printed before the kernels were compiled: {seen}"
    assert "open http://127.0.0.1:" in capsys.readouterr().out
