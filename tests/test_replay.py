"""`mm-lab serve --replay FILE.csv` without a browser: the scene and the charts get the file's rows at
the timeline's instant, nothing is integrated, the settings are read only, and "Run this scenario
live" starts a live run of the file's scenario (which, noise-free, reproduces the file's rows).

GUI values are set on the server side (`set_value`), which runs the callbacks a browser's change runs.
"""

from __future__ import annotations

import functools
import json
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import polling
import pytest
from live_app import capture, lab_mode, panel, presenter, shared
from viser.extras import ViserUrdf
from viser_wire import WireSwarm, shown

from app.cli import main
from app.sim.recorder import COLUMN_INDEX as C
from app.sim.recorder import read_csv
from app.sim.recording_io import read_recording
from app.sim.scenario import Scenario
from app.ui.panel import export
from app.ui.panel.panels import set_value
from app.ui.panel.replay_panel import ReplayControls
from app.ui.panel.seat import SYNC_HOLD, Seat
from app.ui.run.replay import ReplayThread
from app.ui.run.sim_thread import SimThread
from app.ui.server import AppServer
from app.ui.session import Session
from app.ui.view.plots import WINDOW

wait_for = functools.partial(polling.wait_for, timeout=10.0)
_Q = [C[name] for name in ("x_c", "y_c", "phi", "theta_r", "theta_l", "theta_1", "theta_2")]


@pytest.fixture(scope="module")
def csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 2 s headless run under a square force (it flips at 0.5 s: the rows change fast)."""
    path = tmp_path_factory.mktemp("replay") / "run.csv"
    argv = ["run", "--duration", "2", "--force", "square", "--force-period", "1", "--out", str(path), "--quiet"]
    assert main(argv) == 0
    return path


@pytest.fixture
def app(csv: Path) -> Iterator[AppServer]:
    server = AppServer(port=0, lessons=[], wait_for_client=False, replay=read_recording(csv)).start()
    try:
        yield server
    finally:
        server.stop()


def _row(data: np.ndarray, t: float) -> np.ndarray:
    return data[int(np.argmin(np.abs(data[:, 0] - t)))]


def test_the_scene_and_the_charts_get_the_files_rows_at_the_timeline(
    app: AppServer, csv: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    session, seat = shared(app), panel(app)
    data = read_csv(csv).data
    assert isinstance(session.runner, ReplayThread)
    time.sleep(0.4)  # it opens paused at the first row: time does not advance unless played
    assert session.runner.snapshot.paused and session.runner.snapshot.t == 0.0
    set_value(seat.timeline.slider, 1.23)  # a drag to 1.23 s
    wait_for(lambda: session.runner.snapshot.t == pytest.approx(1.23), what="the playhead at 1.23 s")
    seen = capture(session, monkeypatch)
    session.render()
    row = _row(data, 1.23)
    assert np.array_equal(seen["snap"].row, row)  # the file's row itself
    window = data[(data[:, 0] <= 1.23 + 1e-9) & (data[:, 0] >= 1.23 - WINDOW - 1e-9)]
    assert np.array_equal(seen["rows"], window)  # every chart: the file's rows up to the instant
    # The robot drawn: every joint frame as viser's own URDF posing puts it for that row's q.
    reference = ViserUrdf(app.server, session.scene.robot.urdf_path, root_node_name="/reference")  # type: ignore[arg-type]
    names = session.scene.urdf.get_actuated_joint_names()
    reference.update_cfg(row[_Q][session.scene._cfg_order])
    assert len(names) == 7
    for mine, theirs in zip(session.scene.urdf._joint_frames, reference._joint_frames, strict=True):
        assert abs(float(np.asarray(mine.wxyz) @ np.asarray(theirs.wxyz))) == pytest.approx(1.0, abs=1e-12)
        assert np.allclose(mine.position, theirs.position, atol=1e-12)
    assert "t = 1.23 s of 2.00 s" in seat.timeline.readout.content and not seat.timeline.resume.visible
    # ← → one row; nothing is integrated: the recorder holds the file's rows, no step was taken.
    seat.keys["left"](None)
    assert session.commands.timeline.cursor == pytest.approx(1.22)
    seat.keys["right"](None)
    seat.keys["right"](None)
    assert session.commands.timeline.cursor == pytest.approx(1.24)
    assert session.runner.sim.step_count == 0 and np.array_equal(session.runner.sim.recorder.array(), data)


def test_play_moves_through_the_file_and_stops_at_its_end(app: AppServer, csv: Path) -> None:
    session, seat = shared(app), panel(app)
    seat.keys["space"](None)  # play
    wait_for(lambda: session.runner.snapshot.t > 0.3, what="the replay to play")
    assert not session.runner.snapshot.paused and "Replaying" in _status(session, seat)
    wait_for(lambda: session.runner.snapshot.paused, timeout=5.0, what="the end of the file")
    assert session.runner.snapshot.t == pytest.approx(2.0) and "End of the recording" in _status(session, seat)
    seat.keys["space"](None)  # Play at the end plays it again from the start
    wait_for(lambda: 0.0 < session.runner.snapshot.t < 1.5 and not session.runner.snapshot.paused, what="again")
    assert session.runner.sim.step_count == 0


def _box(seat: Seat) -> ReplayControls:
    """The seat's replay box (a panel made for a replay has one)."""
    assert seat.replay is not None
    return seat.replay


def _synced(seat: Seat) -> bool:
    """Re-read the shared settings into the panel now (the render loop does it at the status rate)."""
    seat.sync(force=True)
    return True


def _status(session: Session, seat: Seat) -> str:
    seat.update_status(session.runner.snapshot, session.arm_limits)
    return str(seat.panels.status.content)


def test_the_settings_are_read_only(app: AppServer, csv: Path) -> None:
    session, seat = shared(app), panel(app)
    recorded = read_recording(csv).scenario
    p = seat.panels
    assert p.Kf.handle.disabled and p.controller.disabled and p.force.disabled and p.compare.disabled
    assert not (p.play.disabled or p.step.disabled or seat.timeline.slider.disabled or p.speed.disabled)
    assert _box(seat).text.visible and "read only" in _box(seat).text.content and _box(seat).button.visible
    set_value(p.Kf.handle, -4.0)  # what a forged message (or a stale page) would send
    assert session.commands.scenario == recorded and "read only" in (session.commands.notice or "")
    set_value(p.compare, "none")
    assert session.commands.compare is None and isinstance(session.runner, ReplayThread)
    seat.sync(now=time.monotonic() + SYNC_HOLD)  # the render loop's next sync once the user's hold is over
    assert p.Kf.value == pytest.approx(5e-3)  # the refused value is not left on show
    with pytest.raises(Exception, match="no state to resume"):
        session.commands.timeline.branch()
    session.render()
    assert not session.scene.handle.visible  # no force reaches a recording: no drag handle
    download = export.live_recording(session.runner, session.commands.scenario)  # Download CSV: the file back
    assert np.array_equal(download.data, read_csv(csv).data) and Scenario.from_dict(download.scenario) == recorded


def test_run_this_scenario_live_runs_the_files_scenario_beside_the_recording(
    app: AppServer, csv: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    session, seat = shared(app), panel(app)
    recorded = read_recording(csv)
    set_value(_box(seat).button, True)  # a click
    runner = session.runner
    assert isinstance(runner, SimThread) and not isinstance(runner, ReplayThread)
    assert runner.sim.scenario == recorded.scenario and session.commands.scenario == recorded.scenario
    wait_for(lambda: runner.snapshot.t > 1.0, what="the live run")
    runner.paused = True
    wait_for(lambda: runner.snapshot.paused, what="paused")
    live = runner.sim.recorder.array()
    data = recorded.recording.data
    n = min(len(live), len(data))
    assert n > 100 and np.allclose(
        live[:n], data[:n], rtol=1e-8, atol=1e-9
    )  # noise-free: the same run (CSV: 10 digits)
    seen = capture(session, monkeypatch)
    session.render()
    twin = seen["snap"].twin
    assert twin is not None and twin.controller == "the recording run.csv"
    at_or_before = data[data[:, 0] <= seen["snap"].t + 1e-9][-1]
    assert np.array_equal(twin.row, at_or_before) and seen["twin_rows"] is not None  # in step with the run
    wait_for(lambda: _synced(seat) and not seat.panels.Kf.handle.disabled, what="the settings enabled")
    assert not _box(seat).button.visible and not _box(seat).text.visible
    session.render()
    assert session.scene.handle.visible
    set_value(seat.panels.Kf.handle, -4.0)  # live now: a change is taken
    assert session.commands.scenario.Kf == pytest.approx((1e-4,))


def test_a_recorded_controller_file_is_shown_but_never_run(tmp_path: Path) -> None:
    run = read_recording(_student_csv(tmp_path))
    server = AppServer(port=0, lessons=[], wait_for_client=False, replay=run).start()
    try:
        session, seat = shared(server), panel(server)
        assert "(recorded, not loaded)" in seat.panels.controller.value
        assert not _box(seat).button.visible and "--controller" in shown(_box(seat).text.content)
        with pytest.raises(Exception, match="only when its command line names it"):
            session.commands.run_live()
        assert isinstance(session.runner, ReplayThread)
    finally:
        server.stop()


def _student_csv(folder: Path) -> Path:
    """A recording whose scenario names a controller file this process never trusted."""
    source = folder / "built_in.csv"
    assert main(["run", "--duration", "0.5", "--controller", "estimated", "--out", str(source), "--quiet"]) == 0
    lines = source.read_text().split("\n")
    i = next(k for k, line in enumerate(lines) if line.startswith("# scenario: "))
    scenario = json.loads(lines[i][len("# scenario: ") :])
    scenario["controller"] = str(folder / "never_trusted_controller.py")
    lines[i] = "# scenario: " + json.dumps(scenario)
    out = folder / "student_run.csv"
    out.write_text("\n".join(lines))
    return out


def test_presenter_mode_a_locked_viewer_cannot_scrub_the_replay(csv: Path) -> None:
    server = AppServer(port=0, lessons=[], wait_for_client=False, mode="presenter", replay=read_recording(csv)).start()
    try:
        session = shared(server)
        seat = Seat(session.target.gui, session.commands, [], passcode=presenter(server).lock)
        set_value(seat.timeline.slider, 1.0)
        seat.keys["space"](None)
        set_value(_box(seat).button, True)
        assert session.runner.paused and session.commands.timeline.cursor == 0.0
        assert isinstance(session.runner, ReplayThread) and _box(seat).button.disabled
    finally:
        server.stop()


def test_lab_mode_gives_every_browser_its_own_replay(csv: Path, swarm: WireSwarm) -> None:
    server = AppServer(port=0, lessons=[], mode="lab", replay=read_recording(csv)).start()
    try:
        a, _ = swarm.connect(server.urls()[0], 2)
        mode = lab_mode(server)
        wait_for(lambda: len(mode.sessions()) == 2, what="two sessions")
        sessions = {id(s): s for s in mode.sessions()}
        assert all(isinstance(s.runner, ReplayThread) for s in sessions.values())

        def scrubbed() -> bool:
            # sent again until it lands: a's panel may still be (re)built when its timeline first shows
            try:
                swarm.set_value(a, a.find("timeline"), 1.5)
            except KeyError:
                return False
            time.sleep(0.2)
            return sorted(s.runner.snapshot.t for s in mode.sessions()) == [0.0, 1.5]

        wait_for(scrubbed, what="a's scrub only")
    finally:
        server.stop()


def test_a_recorded_controller_file_named_on_the_command_line_runs_live(tmp_path: Path) -> None:
    solution = ROOT / "lessons" / "exercises" / "solutions" / "05_force_estimation.py"
    out = tmp_path / "student.csv"
    assert main(["run", "--controller", str(solution), "--duration", "0.5", "--out", str(out), "--quiet"]) == 0
    server = AppServer(port=0, lessons=[], wait_for_client=False, replay=read_recording(out)).start()
    try:
        session, seat = shared(server), panel(server)
        assert _box(seat).button.visible  # `mm-lab run` trusted it, as `serve --controller FILE.py` does
        set_value(_box(seat).button, True)
        runner = session.runner
        assert not isinstance(runner, ReplayThread) and runner.sim.student is not None
        wait_for(lambda: runner.snapshot.t > 0.3, what="the file running live")
    finally:
        server.stop()


ROOT = Path(__file__).resolve().parents[1]
