"""Downloads from the live app: the run as CSV (the schema of `mm-lab run --out`), a figure and a page.

The CSV is `Recording.write_csv` of the live recorder's rows (the last LIVE_LOG_SECONDS of the
run) with the scenario as it is now, its duration set to the run's simulated time: so
`mm-lab run --from FILE` replays the current settings from t = 0 for as long as the live run went.
Settings changed during the live run, the drag force and the speed are not part of a scenario;
the status line of the file says so. While a comparison twin runs, the figure shows the run and
the twin side by side (the layout of the paper's Fig. 3); the CSV holds the run only. The page is
`mm-lab publish` of the same rows (what the CSV would give, published).
"""

from __future__ import annotations

import math
import tempfile
import threading
from pathlib import Path

import numpy as np

from app.control.controllers import ControllerSpec
from app.model.robot import RobotModel
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from app.sim.simulation import StopReason
from app.ui.run.replay import ReplayThread
from app.ui.run.sim_thread import LIVE_LOG_SECONDS, SimThread

#: matplotlib's rcParams are global: one figure is drawn at a time (a figure takes ~1 s).
_FIGURE_LOCK = threading.Lock()


def _recording(
    rows: np.ndarray,
    scenario: Scenario,
    stop: StopReason | None,
    what: str,
    psi_true: np.ndarray,
    spec: ControllerSpec | None = None,
) -> Recording:
    """Rows of a rolling log as a Recording whose scenario replays the current settings from t = 0."""
    t_end = float(rows[-1, 0]) if rows.shape[0] else 0.0
    duration = max(scenario.log_dt, math.ceil(t_end / scenario.log_dt - 1e-9) * scenario.log_dt)
    replay = scenario.replace(duration=round(duration, 9))
    span = f"t = {rows[0, 0]:.2f} to {t_end:.2f} s" if rows.shape[0] else "no rows yet"
    notes = [f"{what} from mm-lab serve, rows {span} (the app keeps the last {LIVE_LOG_SECONDS:g} s)"]
    notes.append("settings as at download; live changes, the speed and drag forces are not replayed")
    if stop is None:
        status, message = "ok", "; ".join(notes)
    else:
        status, message = stop.status, f"{stop.message}; " + "; ".join(notes)
    psi = tuple(np.asarray(psi_true, dtype=float).tolist())
    return Recording(rows, replay.to_dict(), status, message, psi, spec)


def live_recording(runner: SimThread, scenario: Scenario) -> Recording:
    """The live run's last LIVE_LOG_SECONDS as a Recording (rows of the rolling log, the current settings);
    a replay's: the recording itself, every row."""
    if isinstance(runner, ReplayThread):
        return runner.run.recording
    snap = runner.snapshot
    rows = runner.sim.recorder.window(LIVE_LOG_SECONDS)  # the log holds up to twice that (app.sim.recorder)
    spec = runner.sim.controller_spec  # a controller file's: its `name` goes into the CSV and the page
    return _recording(
        rows, scenario, snap.stop, "live run", snap.psi_true, spec if spec.name == scenario.controller else None
    )


def twin_recording(runner: SimThread, scenario: Scenario) -> Recording | None:
    """The comparison twin's run so far (the same settings, its own controller), or None without one."""
    twin = runner.snapshot.twin
    if twin is None:
        return None
    return _recording(
        twin.recorder.window(LIVE_LOG_SECONDS),
        scenario.replace(controller=twin.controller, **twin.overrides),
        twin.stop,
        "comparison twin of a live run",
        runner.snapshot.psi_true,
    )


def csv_bytes(rec: Recording) -> bytes:
    """The recording as `mm-lab run --out` writes it."""
    with tempfile.TemporaryDirectory(prefix="mm-lab-") as folder:
        path = Path(folder) / "run.csv"
        rec.write_csv(path)
        return path.read_bytes()


def figure_bytes(rec: Recording, twin: Recording | None = None) -> bytes:
    """The recording as PNG: `figure_for_recording`, or beside its twin like the paper's Fig. 3."""
    from app.figures import comparison_figure, figure_for_recording, figure_png, force_description

    with _FIGURE_LOCK:
        if twin is None or twin.data.shape[0] < 2:
            return figure_png(figure_for_recording(rec))
        title = f"This run (left) vs its comparison twin (right): {force_description(rec.scenario)}"
        return figure_png(comparison_figure(rec, twin, title))


def page_bytes(rec: Recording, robot: RobotModel, stem: str) -> bytes:
    """The recording as `mm-lab publish` writes it: one offline HTML page (3D replay, charts, scenario)."""
    from app.ui.publish import publish_html

    return publish_html(rec, robot, f"{stem}.csv")


def file_stem(rec: Recording) -> str:
    """'mm-lab_adaptive_constant_t42s': controller, force and simulated time."""
    t = float(rec.data[-1, 0]) if rec.data.shape[0] else 0.0
    return f"mm-lab_{rec.scenario.get('controller', 'run')}_{rec.scenario.get('force', '')}_t{t:.0f}s"
