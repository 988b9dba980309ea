"""Student code runs supervised (app.sim.supervisor): whatever a controller file does, only its own run stops.

Hostile files (loop, sleep, KeyboardInterrupt, a BaseException of its own, os._exit, memory) under
`Simulation`, `mm-lab run`, `mm-lab grade` and the live server; memory limits are set low here
(300 MB), never the machine's.
"""

from __future__ import annotations

import functools
import json
import os
import textwrap
import time
from pathlib import Path

import numpy as np
import polling
import pytest
from live_app import lab_mode, shared
from viser_wire import WireSwarm, shown

from app.cli import main
from app.sim import controller_files, supervisor
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.sim.supervisor import Supervision
from app.sim.sweep_table import read_sweep
from app.ui.panel.status import status_markdown
from app.ui.run.sim_thread import SimThread
from app.ui.server import AppServer
from app.ui.session import Session

ROOT = Path(__file__).resolve().parents[1]
THEOREM_2 = (ROOT / "lessons" / "exercises" / "solutions" / "05_force_estimation.py").read_text()
LOW = Supervision(call_seconds=1.0, load_seconds=2.0, memory_mb=300.0)

wait_for = functools.partial(polling.wait_for, timeout=20.0)

#: What each hostile body does at t > 0.3 s, and what the run's message must say.
HOSTILE = {
    "loop": ("while True:\n    pass", "control(obs) did not return within 1 s"),
    "sleep": ("time.sleep(5)", "control(obs) did not return within 1 s"),
    "keyboard_interrupt": ("raise KeyboardInterrupt", "control(obs) raised KeyboardInterrupt"),
    "base_exception": ("raise Quit('bye')", "control(obs) raised Quit: bye"),
    "os_exit": ("os._exit(3)", "the controller's process ended with exit code 3"),
    "memory": ("KEEP.append(np.ones(20_000_000))", "control(obs) used more than 300 MB of memory"),
}


def hostile(tmp_path: Path, body: str, name: str = "ctrl.py") -> Path:
    """The Theorem 2 solution, turning hostile from t = 0.3 s with `body`; the line of `body` is `line`."""
    path = tmp_path / name
    path.write_text(
        THEOREM_2
        + textwrap.dedent(
            """
            import os
            import time

            import numpy as np

            KEEP = []


            class Quit(BaseException):
                pass


            _good = control


            def control(obs):
                if obs.t > 0.3:
                    BODY
                return _good(obs)
            """
        ).replace("BODY", body.replace("\n", "\n" + " " * 8))
    )
    return path


def body_line(path: Path) -> int:
    """The line of the hostile body (the line after `if obs.t > 0.3:`)."""
    return path.read_text().splitlines().index("    if obs.t > 0.3:") + 2


@pytest.fixture(autouse=True)
def low_limits() -> object:
    before = supervisor.current()
    supervisor.configure(LOW)
    yield
    supervisor.configure(before)


@pytest.mark.parametrize("kind", list(HOSTILE))
def test_a_hostile_file_stops_its_own_run_with_file_line_and_what_happened(tmp_path: Path, kind: str) -> None:
    body, expected = HOSTILE[kind]
    path = hostile(tmp_path, body)
    controller_files.trust(path)
    sim = Simulation(Scenario(controller=str(path), duration=2.0))
    rec = sim.run()
    assert rec.status == "controller_error", rec.message
    assert expected in rec.message and str(path) in rec.message, rec.message
    if kind != "os_exit":  # a process that ended has no line to show; a loop is on either of its lines
        line = body_line(path)
        assert f"{path}:{line}:" in rec.message or f"{path}:{line + 1}:" in rec.message, rec.message
    t = rec.column("t")
    assert 0.2 <= t[-1] <= 0.32 and len(t) >= 20  # the rows up to the failure are kept
    assert np.isfinite(rec.column("x_ee")).all()
    # This process is untouched, and a Reset runs the file again, in a fresh worker, up to the same point.
    started = sim.worker.started if sim.worker else 0
    sim.reset()
    rec = sim.run()
    assert rec.status == "controller_error" and expected in rec.message
    assert sim.worker is not None and sim.worker.started >= started


def test_files_that_misbehave_while_loading_do_not_load(tmp_path: Path) -> None:
    cases = {
        "while True:\n    pass\n": "loading the file did not finish within 2 s",
        "raise KeyboardInterrupt\n": "loading the file raised KeyboardInterrupt",
        "import os\nos._exit(4)\n": "ended with exit code 4",
    }
    for i, (source, expected) in enumerate(cases.items()):
        path = tmp_path / f"bad{i}.py"
        path.write_text(source + "def control(obs):\n    return {'tau': [0, 0, 0, 0]}\n")
        file = controller_files.ControllerFile(path)
        assert file.current is None and expected in str(file.error), file.error


def test_a_slow_file_returns_each_request_within_the_budget(tmp_path: Path) -> None:
    """0.05 s per call: a live tick comes back after about its budget, with some steps done, not 40 calls later."""
    path = tmp_path / "slow.py"
    path.write_text("import time\ndef control(obs):\n    time.sleep(0.05)\n    return {'tau': [0, 0, 0, 0]}\n")
    controller_files.trust(path)
    sim = Simulation(Scenario(controller=str(path), duration=1.0))
    done = sim.advance(100, budget=0.1)
    assert 1 <= done < 10 and sim.stop is None
    assert sim.t == pytest.approx(done * sim.scenario.dt)


def test_run_exits_1_and_keeps_the_csv_of_a_file_that_hangs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = hostile(tmp_path, "while True:\n    pass")
    out = tmp_path / "run.csv"
    code = main(["run", "--controller", str(path), "--duration", "1", "--out", str(out), "--call-limit", "1"])
    assert code == 1
    err = capsys.readouterr().err
    assert "did not return within 1 s" in err and f"{path}:" in err
    rows = out.read_text().splitlines()
    assert len([r for r in rows if not r.startswith("#")]) > 20


def test_sweep_runs_the_files_its_command_line_names_and_a_failing_one_is_its_row(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good, bad = tmp_path / "good.py", hostile(tmp_path, "raise KeyboardInterrupt", name="bad.py")
    good.write_text(THEOREM_2)
    out = tmp_path / "sweep.csv"
    argv = ["sweep", "--duration", "0.5", "--vary", f"controller={good},{bad}", "--out", str(out), "--workers", "2"]
    assert main(argv) == 0  # a sweep that ran: its rows say which runs were not ok
    status = {Path(r["controller"]).name: r["status"] for r in read_sweep(out).rows}
    assert status == {"good.py": "ok", "bad.py": "controller_error"}
    with pytest.raises(SystemExit) as refused:
        main(["sweep", "--controller", str(tmp_path / "gone.py"), "--vary", "k=1,2", "--out", str(out)])
    assert refused.value.code == 2
    assert "gone.py: cannot read the controller file" in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["loop", "keyboard_interrupt", "memory"])
def test_grade_always_writes_the_results_json(tmp_path: Path, kind: str) -> None:
    path = hostile(tmp_path, HOSTILE[kind][0])
    results = tmp_path / "results.json"
    code = main(
        [
            "grade",
            str(path),
            "--lesson",
            "5",
            "--results",
            str(results),
            "--quiet",
            "--call-limit",
            "1",
            "--memory-limit",
            "300",
        ]
    )
    assert code == 1
    data = json.loads(results.read_text())
    assert data["score"] < 10 and len(data["tests"]) >= 3
    assert any(HOSTILE[kind][1] in t["output"] for t in data["tests"]), data


def test_grade_is_bounded_by_its_time_limit(tmp_path: Path) -> None:
    """A file that is slow everywhere (0.2 s a call, always under the call limit) is cut by the grade's limit."""
    path = tmp_path / "slow.py"
    path.write_text("import time\ndef control(obs):\n    time.sleep(0.2)\n    return {'tau': [0, 0, 0, 0]}\n")
    results = tmp_path / "results.json"
    start = time.monotonic()
    code = main(["grade", str(path), "--lesson", "5", "--results", str(results), "--quiet", "--time-limit", "4"])
    assert code == 1
    data = json.loads(results.read_text())
    assert data["score"] == 0 and any("the grade's time limit of 4 s ran out" in t["output"] for t in data["tests"])
    assert time.monotonic() - start < 60  # not the hours the file would take (a bound, not a timing)


def test_the_status_says_not_advancing_while_the_file_does_not_return(tmp_path: Path) -> None:
    supervisor.configure(Supervision(call_seconds=4.0, memory_mb=300.0))
    path = hostile(tmp_path, "time.sleep(30)")
    controller_files.trust(path)
    runner = SimThread(Scenario(controller=str(path)))
    runner.start()
    try:
        wait_for(lambda: runner.current().stall is not None, what="the stall shown")
        snap = runner.current()
        assert 0.25 < snap.t < 0.32 and snap.rtf == 0.0
        text = shown(status_markdown(snap, np.array([[-3.0, 3.0], [-3.0, 3.0]])))
        assert "Not advancing" in text and "control(obs) of ctrl.py has not returned for" in text
        assert "Running" not in text
        wait_for(lambda: runner.snapshot.stop is not None, what="the stop at the call limit")
        assert "did not return within 4 s" in runner.snapshot.stop.message  # type: ignore[union-attr]
        assert "Not advancing" not in status_markdown(runner.current(), np.array([[-3.0, 3.0], [-3.0, 3.0]]))
    finally:
        runner.stop()
        runner.sim.close()


def status(session: Session) -> str:
    """Every seat's status line on this session."""
    return "\n".join(str(seat.panels.status.content) for seat in session.seats)  # type: ignore[attr-defined]


def save(path: Path, source: str) -> None:
    before = path.stat().st_mtime_ns if path.exists() else 0
    path.write_text(source)
    if path.stat().st_mtime_ns == before:
        os.utime(path, ns=(before + 1_000_000, before + 1_000_000))


def _per_second(clock: np.ndarray) -> list[float]:
    """Simulated seconds per wall second over every 1 s window of (wall times, sim times)."""
    wall, t = clock
    rates = []
    for i in range(len(wall)):
        j = int(np.searchsorted(wall, wall[i] + 1.0))
        if j < len(wall):
            rates.append(float((t[j] - t[i]) / (wall[j] - wall[i])))
    return rates


def test_lab_a_file_that_hangs_stops_only_its_seat(tmp_path: Path, swarm: WireSwarm) -> None:
    """Two students: one on the built-in law, one on the file, which is saved as `while True`.

    The file's seat says so and stops; the other keeps real time in every second, and a save that
    fixes the file runs it again.
    """
    supervisor.configure(Supervision(call_seconds=2.0, memory_mb=300.0))
    path = tmp_path / "ctrl.py"
    save(path, THEOREM_2)
    controller_files.trust(path)
    app = AppServer(Scenario(controller=str(path)), port=0, lessons=[], wait_for_client=False, mode="lab").start()  # type: ignore[arg-type]
    try:
        a, _b = swarm.connect(app.urls()[0], n=2)
        mode = lab_mode(app)
        wait_for(lambda: len(mode.sessions()) == 2, what="two simulations")
        wait_for(lambda: a.has("controller"), what="the first student's panel")
        swarm.set_value(a, a.find("controller", "GuiDropdownMessage"), "adaptive")
        wait_for(
            lambda: sorted(s.commands.scenario.controller for s in mode.sessions()) == sorted(["adaptive", str(path)]),
            what="one seat on the built-in law",
        )
        builtin = next(s for s in mode.sessions() if s.commands.scenario.controller == "adaptive")
        filed = next(s for s in mode.sessions() if s is not builtin)
        wait_for(lambda: filed.runner.snapshot.t > 0.5, what="the file running")
        before = []
        end = time.monotonic() + 2.0
        while time.monotonic() < end:  # what this machine gives the built-in seat now (other work slows both)
            before.append((time.monotonic(), builtin.runner.snapshot.t))
            time.sleep(0.05)
        floor = 0.95 * min(1.0, min(_per_second(np.array(before).T)))
        save(path, THEOREM_2.replace("def control(obs):", "def control(obs):\n    while True:\n        pass", 1))
        clock = []
        seen_stall = False
        end = time.monotonic() + 6.0
        while time.monotonic() < end:
            clock.append((time.monotonic(), builtin.runner.snapshot.t))
            seen_stall = seen_stall or "Not advancing" in str(filed.seats[0].panels.status.content)  # type: ignore[attr-defined]
            time.sleep(0.05)
        wait_for(lambda: filed.runner.snapshot.stop is not None, what="the file's run stopped")
        stop = filed.runner.snapshot.stop
        assert stop is not None and "control(obs) did not return within 2 s" in stop.message
        assert seen_stall, "the file's seat was never told it is not advancing"
        rates = _per_second(np.array(clock).T)
        worst = f"the built-in seat ran at {min(rates):.2f}x real time in its worst second (floor {floor:.2f})"
        assert min(rates) > floor, worst
        assert builtin.runner.snapshot.stop is None
        generation = filed.runner.snapshot.generation
        save(path, THEOREM_2)
        wait_for(lambda: filed.runner.snapshot.generation > generation, what="the restart on the fixed file")
        wait_for(lambda: filed.runner.snapshot.t > 0.5 and filed.runner.snapshot.stop is None, what="running again")
    finally:
        app.stop()


def test_open_mode_a_keyboard_interrupt_stops_the_run_and_another_controller_recovers(
    tmp_path: Path, swarm: WireSwarm
) -> None:
    path = hostile(tmp_path, HOSTILE["keyboard_interrupt"][0])
    controller_files.trust(path)
    app = AppServer(Scenario(controller=str(path)), port=0, lessons=[], wait_for_client=False).start()  # type: ignore[arg-type]
    try:
        (client,) = swarm.connect(app.urls()[0])
        session = shared(app)
        wait_for(lambda: session.runner.snapshot.stop is not None, what="the file's KeyboardInterrupt")
        stop = session.runner.snapshot.stop
        assert stop is not None and f"{path}:{body_line(path)}: control(obs) raised KeyboardInterrupt" in stop.message
        wait_for(lambda: "KeyboardInterrupt" in status(session), what="the status line saying so")
        assert "Running" not in status(session)
        swarm.set_value(client, client.find("controller", "GuiDropdownMessage"), "adaptive")
        wait_for(lambda: session.runner.snapshot.stop is None, what="the restart under the built-in law")
        wait_for(lambda: session.runner.snapshot.t > 0.5, what="the built-in law running")
        wait_for(lambda: "Running" in status(session), what="the status line saying Running")
    finally:
        app.stop()
