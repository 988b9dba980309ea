"""`mm-lab serve --controller FILE.py` without a browser: the file offered, run, reloaded on save, its errors.

A raw websocket client (tests/viser_wire.py) keeps the page "open" (the render loop, which follows
the file's reloads, renders only while a browser watches) and sends what a browser would; the
simulation is read in its own thread with `runner.query`.
"""

from __future__ import annotations

import functools
import os
import textwrap
import time
import urllib.request
from pathlib import Path

import numpy as np
import polling
import pytest
from live_app import lab_mode, panel, shared
from viser_wire import WireClient, WireSwarm, shown

from app.cli import main
from app.sim import controller_files as student
from app.sim.recorder import COLUMN_INDEX as C
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.ui.panel.panels import COMPARE_OFF, set_value
from app.ui.server import AppServer
from app.ui.session import Session

ROOT = Path(__file__).resolve().parents[1]
THEOREM_2 = (ROOT / "lessons" / "exercises" / "solutions" / "05_force_estimation.py").read_text()
NAME = "my force estimator (Theorem 2)"

wait_for = functools.partial(polling.wait_for, timeout=15.0)


def save(path: Path, source: str) -> None:
    """Write the file as an editor saves it (a new modification time, even within one clock tick)."""
    before = path.stat().st_mtime_ns if path.exists() else 0
    path.write_text(textwrap.dedent(source))
    if path.stat().st_mtime_ns == before:
        os.utime(path, ns=(before + 1_000_000, before + 1_000_000))


def theorem_2(**replace: str) -> str:
    """The README's Theorem 2 file, with some text replaced."""
    source = THEOREM_2
    for old, new in replace.items():
        assert old in source, old
        source = source.replace(old, new)
    return source


@pytest.fixture
def ctrl(tmp_path: Path) -> Path:
    path = tmp_path / "ctrl.py"
    save(path, THEOREM_2)
    student.trust(path)  # what `mm-lab serve --controller ctrl.py` does first
    return path


def start(path: Path, **kw: object) -> AppServer:
    return AppServer(Scenario(controller=str(path)), port=0, lessons=[], wait_for_client=False, **kw).start()  # type: ignore[arg-type]


def options(client: WireClient, label: str) -> tuple[str, ...]:
    """A dropdown's options as the browser has them (creation message, then updates)."""
    try:
        uuid = client.find(label, "GuiDropdownMessage")
    except KeyError:  # not received yet
        return ()
    return tuple(client.props.get(uuid, {}).get("options", client.widgets[uuid]["props"]["options"]))


def offers(client: WireClient, label: str) -> bool:
    """Whether the page's controller dropdown offers `label`."""
    return label in options(client, "controller")


def restarted(session: Session, generation: int) -> bool:
    """Whether the session's run was reset since `generation`."""
    return session.runner.snapshot.generation > generation


def status(session: Session) -> str:
    """Every seat's status line on this session."""
    return "\n".join(shown(str(seat.panels.status.content)) for seat in session.seats)  # type: ignore[attr-defined]


def t_now(session: Session) -> float:
    return float(session.runner.snapshot.t)


def test_the_file_is_offered_by_name_and_runs(ctrl: Path, swarm: WireSwarm) -> None:
    app = start(ctrl)
    try:
        (client,) = swarm.connect(app.urls()[0])
        label = f"{NAME} (ctrl.py)"
        wait_for(lambda: label in options(client, "controller"), what="the file's name in the dropdown")
        assert options(client, "controller")[:4] == ("none", "measured", "estimated", "adaptive")
        assert label in options(client, "compare with")
        session = shared(app)
        assert panel(app).panels.controller.value == label
        wait_for(lambda: t_now(session) > 1.0, what="t > 1 s")
        name = session.runner.query(lambda s: s.student.controller.name if s.student else None)
        assert name == NAME
        f_hat = session.runner.snapshot.row[[C["f_x_hat"], C["f_y_hat"]]]
        assert np.linalg.norm(f_hat) > 10.0  # Eq. (34) is integrating towards F = [50, 20] N
    finally:
        app.stop()


def test_save_reloads_and_restarts_a_broken_save_pauses_until_fixed(ctrl: Path, swarm: WireSwarm) -> None:
    app = start(ctrl)
    try:
        (client,) = swarm.connect(app.urls()[0])
        session = shared(app)
        wait_for(lambda: t_now(session) > 1.5, what="t > 1.5 s")
        generation = session.runner.snapshot.generation
        saved = time.monotonic()
        save(ctrl, theorem_2(**{f'name = "{NAME}"': 'name = "version 2"'}))
        wait_for(lambda: session.runner.snapshot.generation > generation, what="the restart after a save")
        assert time.monotonic() - saved < 3.0  # within ~2 s of the save (poll 0.5 s, then the render loop)
        assert t_now(session) < 1.0 and session.runner.snapshot.stop is None
        wait_for(lambda: "reloaded ctrl.py (version 2): restarted at t = 0" in status(session), what="the notice")
        wait_for(lambda: "version 2 (ctrl.py)" in options(client, "controller"), what="the new name in the page")
        assert session.runner.query(lambda s: s.student.controller.name if s.student else None) == "version 2"

        # A syntax error: the run stops at once with the file and the line, the old version does not go on.
        save(ctrl, theorem_2(**{"n_states = 2": "n_states = = 2"}))
        line = next(i for i, text in enumerate(ctrl.read_text().splitlines(), 1) if "= = 2" in text)
        stop = wait_for(lambda: session.runner.snapshot.stop, what="the stop after a broken save")
        assert stop.status == "controller_error" and f"{ctrl}:{line}: syntax error" in stop.message
        wait_for(lambda: f"ctrl.py:{line}: syntax error" in status(session), what="the error on the status line")
        assert "Paused" in status(session) and "Fix the file and save it" in status(session)
        assert "does not load" in status(session)
        t_frozen = t_now(session)
        panel(app).commands.reset()  # Reset does not bring the previous version back
        time.sleep(0.5)
        assert session.runner.snapshot.stop is not None and t_now(session) == pytest.approx(0.0, abs=t_frozen + 1e-9)
        assert session.runner.query(lambda s: s.student) is None
        with urllib.request.urlopen(app.urls()[0], timeout=10) as response:  # the server still serves
            assert response.status == 200
        wait_for(lambda: f"ctrl.py:{line}: syntax error" in client.shown_text(), what="the error in the page")
        swarm.set_value(client, client.find("speed ×", "GuiSliderMessage"), 2.0)  # and it still listens
        wait_for(lambda: session.runner.speed == 2.0, what="a change sent while stopped")

        # It loads but raises at t > 0.3 s: runs from t = 0, stops there with the line of the raise.
        save(
            ctrl,
            THEOREM_2
            + "\n\n_good = control\n\n\ndef control(obs):\n    if obs.t > 0.3:\n        raise KeyError('gain')\n"
            "    return _good(obs)\n",
        )
        raise_line = len(ctrl.read_text().splitlines()) - 1
        stop = wait_for(
            lambda: (s := session.runner.snapshot.stop) is not None and "raised" in s.message and s,
            what="the controller's exception",
        )
        assert f"{ctrl}:{raise_line}: control(obs) raised KeyError: 'gain'" in stop.message
        assert 0.29 < stop.t < 0.32

        # Fixed: runs again from t = 0.
        generation = session.runner.snapshot.generation
        save(ctrl, THEOREM_2)
        wait_for(lambda: session.runner.snapshot.generation > generation, what="the restart after the fix")
        wait_for(lambda: t_now(session) > 0.6, what="running past 0.3 s again")
        assert session.runner.snapshot.stop is None
    finally:
        app.stop()


def test_the_sliders_gains_reach_obs_live(ctrl: Path, swarm: WireSwarm) -> None:
    save(ctrl, theorem_2(**{'"F_hat": F_hat}': '"F_hat": [obs.K[0], obs.lam[0]]}'}))
    student.trust(ctrl)  # loaded as the command line would, before the server starts
    app = start(ctrl)
    try:
        swarm.connect(app.urls()[0])
        session, p = shared(app), panel(app).panels
        wait_for(lambda: session.runner.snapshot.row[C["f_x_hat"]] == 100.0, what="obs.K = 100 (the default)")
        generation = session.runner.snapshot.generation
        set_value(p.K.handle, 2.3)  # log10 K
        set_value(p.lam.handle, 0.5)  # log10 Lambda
        wait_for(
            lambda: np.allclose(session.runner.snapshot.row[[C["f_x_hat"], C["f_y_hat"]]], [10**2.3, 10**0.5]),
            what="the new K and Lambda in obs",
        )
        snapshot = session.runner.snapshot
        assert snapshot.stop is None and snapshot.generation == generation  # live: no restart
    finally:
        app.stop()


def test_compare_a_builtin_beside_the_file_and_the_file_beside_a_builtin(ctrl: Path, swarm: WireSwarm) -> None:
    app = start(ctrl)
    try:
        swarm.connect(app.urls()[0])
        session, p = shared(app), panel(app).panels
        set_value(p.compare, "estimated")
        wait_for(lambda: (tw := session.runner.snapshot.twin) is not None and tw.row[0] > 1.0, what="the twin")
        twin = session.runner.snapshot.twin
        assert twin is not None and twin.controller == "estimated"
        runner = session.runner
        rows = runner.query(lambda s: (s.recorder.last(), runner.twin.recorder.last()))  # type: ignore[union-attr]
        assert rows[0] is not None and rows[1] is not None
        # The Theorem 2 file and the built-in Theorem 2 twin: the same run, to round-off.
        assert rows[0][0] == rows[1][0] and np.allclose(rows[0][1:], rows[1][1:], atol=1e-9, equal_nan=True)
        set_value(p.controller, "adaptive")
        set_value(p.compare, f"{NAME} (ctrl.py)")
        wait_for(lambda: (tw := session.runner.snapshot.twin) is not None and tw.controller == str(ctrl), what="twin")
        assert session.commands.compare == str(ctrl)
        wait_for(lambda: session.runner.snapshot.twin.row[0] > 0.5, what="the file's twin running")  # type: ignore[union-attr]
        assert session.runner.snapshot.twin.stop is None  # type: ignore[union-attr]
        assert session.runner.query(lambda s: s.student) is None  # the run itself: the compiled Theorem 3
        set_value(p.compare, COMPARE_OFF)
    finally:
        app.stop()


def test_nothing_a_browser_sends_is_used_as_a_path(ctrl: Path, tmp_path: Path, swarm: WireSwarm) -> None:
    marker = tmp_path / "executed"
    evil = tmp_path / "evil.py"
    evil.write_text(f"open({str(marker)!r}, 'w').write('x')\ndef control(obs):\n    return {{'tau': [0] * 4}}\n")
    app = start(ctrl)
    try:
        (client,) = swarm.connect(app.urls()[0])
        session = shared(app)
        for label in ("controller", "compare with"):
            wait_for(functools.partial(client.has, label), what=f"the {label!r} dropdown in the panel")
            uuid = client.find(label, "GuiDropdownMessage")
            swarm.set_value(client, uuid, str(evil))
        time.sleep(0.5)
        assert not marker.exists()
        assert session.commands.scenario.controller == str(ctrl) and session.commands.compare is None
        wait_for(lambda: "refused a value" in status(session), what="the refusal on the status line")
    finally:
        app.stop()


def test_presenter_viewers_cannot_choose_a_controller_the_teacher_can(ctrl: Path, swarm: WireSwarm) -> None:
    app = start(ctrl, mode="presenter", passcode="2718")
    try:
        viewer, teacher = swarm.connect(app.urls()[0], n=2)
        session, label = shared(app), f"{NAME} (ctrl.py)"
        for client in (viewer, teacher):
            wait_for(functools.partial(offers, client, label), what="the file in every panel")
        dropdown = viewer.find("controller", "GuiDropdownMessage")
        wait_for(lambda: viewer.disabled(dropdown), what="the viewer's dropdown locked")
        swarm.set_value(viewer, dropdown, "adaptive")  # a forged change from a locked panel
        time.sleep(0.5)
        assert session.commands.scenario.controller == str(ctrl)
        swarm.set_value(teacher, teacher.find("passcode", "GuiTextMessage"), "2718")
        swarm.set_value(teacher, teacher.find("Unlock", "GuiButtonMessage"), True)
        wait_for(lambda: not teacher.disabled(teacher.find("controller", "GuiDropdownMessage")), what="unlocked")
        swarm.set_value(teacher, teacher.find("controller", "GuiDropdownMessage"), "adaptive")
        wait_for(lambda: session.commands.scenario.controller == "adaptive", what="the teacher's choice")
        swarm.set_value(teacher, teacher.find("controller", "GuiDropdownMessage"), label)
        wait_for(lambda: session.commands.scenario.controller == str(ctrl), what="the file chosen again")
        wait_for(lambda: session.runner.query(lambda s: s.student is not None), what="the file running")
    finally:
        app.stop()


def test_lab_mode_every_student_runs_the_file_and_each_reloads_it(ctrl: Path, swarm: WireSwarm) -> None:
    app = start(ctrl, mode="lab")
    try:
        clients = swarm.connect(app.urls()[0], n=2)
        mode = lab_mode(app)
        wait_for(lambda: len(mode.sessions()) == 2, what="two simulations")
        sessions = mode.sessions()
        wait_for(lambda: all(t_now(s) > 0.5 for s in sessions), what="both running")
        assert all(s.runner.query(lambda sim: sim.student is not None) for s in sessions)
        generations = [s.runner.snapshot.generation for s in sessions]
        save(ctrl, theorem_2(**{f'name = "{NAME}"': 'name = "lab v2"'}))
        for s, g in zip(sessions, generations, strict=True):
            wait_for(functools.partial(restarted, s, g), what="every student's restart")
        assert all(s.runner.query(lambda sim: sim.student.controller.name) == "lab v2" for s in sessions)  # type: ignore[union-attr]
        for client in clients:
            wait_for(functools.partial(offers, client, "lab v2 (ctrl.py)"), what="the name in each page")
    finally:
        app.stop()


def test_serve_refuses_a_file_that_does_not_load(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "broken.py"
    path.write_text("def control(obs)\n    return {}\n")
    with pytest.raises(SystemExit) as exit_info:
        main(["serve", "--controller", str(path), "--port", "0"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert f"{path}:1: syntax error" in err and "Traceback" not in err


def test_a_live_switch_between_a_builtin_and_the_file_goes_on_from_the_robots_state(ctrl: Path) -> None:
    """Choosing the file mid-run starts its states at initial_state, the robot where it is; and back."""
    sim = Simulation(Scenario(controller="estimated", duration=4.0))
    sim.advance(1000)
    q_before, f_hat_builtin = sim.y[0:7].copy(), sim.recorder.last()[[C["f_x_hat"], C["f_y_hat"]]]  # type: ignore[index]
    sim.update(sim.scenario.replace(controller=str(ctrl)))
    assert sim.advance(1) == 1 and sim.stop is None
    assert np.allclose(sim.w[:7], q_before, atol=1e-2)  # the robot goes on from where it was (1 ms on)
    assert np.linalg.norm(f_hat_builtin) > 40.0 and np.linalg.norm(sim.w[11:]) < 1.0  # F_hat from initial_state
    sim.advance(999)
    e_ee = np.hypot(*sim.recorder.last()[[C["e_x_ee"], C["e_y_ee"]]])  # type: ignore[index]
    assert sim.stop is None and e_ee < 0.3  # pushed while F_hat re-converges, as from t = 0
    q_file = sim.w[:7].copy()
    sim.update(sim.scenario.replace(controller="adaptive"))
    assert sim.advance(1) == 1 and np.allclose(sim.y[:7], q_file, atol=1e-2)  # and back, from the same state
    sim.advance(999)
    assert sim.stop is None and sim.student is None and sim.t == pytest.approx(3.0)
    q_builtin = sim.y[:7].copy()
    sim.update(sim.scenario.replace(controller=str(ctrl)))  # the file again: its states are not the old ones
    assert sim.advance(1) == 1 and np.allclose(sim.w[:7], q_builtin, atol=1e-2)
    sim.advance(999)
    assert sim.stop is None and sim.t == pytest.approx(4.0)
