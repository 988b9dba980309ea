"""Replaying a recording (`mm-lab serve --replay FILE.csv`): the file's rows in place of a simulation.

`ReplayThread` is a SimThread whose simulation never steps: its recorder holds every row of the
file, and a playhead moves over them at real time x speed while playing (paused at the first row
to begin with, at the last one when it gets there). Its snapshots are the rows at the playhead, so
the scene, the charts and the status line draw a recording exactly as they draw a live run.
`ReplayTimeline` is the session's timeline over the whole file: the cursor is the playhead, a
scrub moves it, and nothing can be branched (a recording has no state to resume: *Run this
scenario live* runs it from t = 0 instead, `Commands.run_live`).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from app.control.controllers import is_controller_file
from app.errors import ConfigError
from app.model.robot import RobotModel
from app.sim.recorder import TIME_TOL, Recorder
from app.sim.recording_io import SavedRun
from app.sim.scenario import Scenario
from app.ui.literal import literal
from app.ui.run.sim_thread import IDLE_TICK, TICK, SimThread, Ticker
from app.ui.run.snapshot import Snapshot
from app.ui.run.timeline import Timeline, View

#: Why a replay's settings cannot be changed (the refusal's notice).
READ_ONLY = (
    "this is a replay: its settings are the recording's and read only; press 'Run this scenario live' "
    "to run them and change them"
)
#: Why a replay's timeline cannot branch.
NO_BRANCH = "a recording holds no state to resume from: press 'Run this scenario live' to run its scenario from t = 0"


def replay_name(run: SavedRun) -> str:
    """The recording's file name, as the page shows it."""
    return Path(run.name).name


class ReplayThread(SimThread):
    """The rows of a recording played back like a run: snapshots from the file, nothing integrated.

    Args:
        run: the recording (`app.sim.recording_io.read_recording`).
        tick: the pacing period [s]; robot: the robot drawn; pacer: lab mode's thread (as SimThread).
    """

    def __init__(
        self, run: SavedRun, *, tick: float = TICK, robot: RobotModel | None = None, pacer: Ticker | None = None
    ) -> None:
        self.run = run
        self._clock = threading.Lock()
        rows = run.recording.data
        self._start, self._end = float(rows[0, 0]), float(rows[-1, 0])
        self._t = self._start  #: the playhead [s]
        psi = run.recording.psi_true  # the plant's Psi as recorded ('# plant:' line), for the Psi_hat/Psi chart
        self._psi = None if psi is None else np.array(psi, dtype=float)
        # A holder of the robot and the rows, never stepped: a built-in law, so that a recording of a
        # controller file the command line did not name is shown without that file being loaded.
        super().__init__(_holder(run.scenario), tick=tick, robot=robot, pacer=pacer)
        recorder = Recorder()  # every row of the file (not a rolling log)
        recorder.extend(rows)
        self.sim.recorder = recorder
        self._paused = True
        self.snapshot = self._make_snapshot(0.0)

    @property
    def span(self) -> tuple[float, float]:
        """(first, last) row times of the recording [s]."""
        return self._start, self._end

    # -- the playhead ------------------------------------------------------------------------------
    @property
    def shown(self) -> float:
        """The time of the row at the playhead [s]."""
        row = self.sim.recorder.at(self._t)
        return float(row[0]) if row is not None else self._start

    def seek(self, t: float) -> float:
        """Move the playhead to the row at or before t (clamped to the file); returns that row's time."""
        row = self.sim.recorder.at(min(max(float(t), self._start), self._end))
        assert row is not None  # a recording has rows
        with self._clock:
            self._t = float(row[0])
        self._wake.set()
        return self._t

    @property
    def paused(self) -> bool:
        """Paused (the start, a scrub, the end, or the user)."""
        return self._paused

    @paused.setter
    def paused(self, value: bool) -> None:
        if not value and self._t >= self._end - TIME_TOL:
            self.seek(self._start)  # Play at the end plays the recording again
        self._paused = bool(value)
        self._wake.set()

    # -- what a live run would do: move the playhead instead, or refuse -----------------------------
    def step(self, seconds: float) -> None:
        """Move the playhead `seconds` on (the Step button, while paused)."""
        self.seek(self._t + seconds)

    def reset(self) -> None:
        """Back to the first row."""
        self.seek(self._start)

    def update(self, scenario: Scenario) -> None:
        raise ConfigError(READ_ONLY)

    def load(self, scenario: Scenario) -> None:
        raise ConfigError(READ_ONLY)

    def compare(self, controller: str | None, overrides: object = None) -> None:
        raise ConfigError(READ_ONLY)

    def drag(self, p_handle: np.ndarray | tuple[float, ...] | None, offset: np.ndarray | None = None) -> None:
        """No force reaches a recording."""

    # -- the thread ----------------------------------------------------------------------------------
    def tick_once(self) -> float:
        """Move the playhead by the wall time since the last tick x speed; publish the row there."""
        self._drain_commands()
        now = time.perf_counter()
        playing = not (self._paused or self.waiting)
        if playing:
            with self._clock:
                self._t = min(self._t + (now - self._last) * self._speed, self._end)
                if self._t >= self._end - TIME_TOL:
                    self._paused = True  # the end of the file: it stays there
        else:
            self._history.clear()
        self._last = now
        self._history.append((now, self._t))
        self.snapshot = self._make_snapshot(self._measured_rtf() if playing else 0.0)
        return max(0.0, (self.tick if playing else IDLE_TICK) - (time.perf_counter() - now))

    def _make_snapshot(self, rtf: float) -> Snapshot:
        row = self.sim.recorder.at(self._t)
        assert row is not None
        return Snapshot(
            t=float(row[0]),
            row=row,
            scenario=self.run.scenario,
            paused=self._paused,
            stop=None,
            speed=self._speed,
            rtf=rtf,
            generation=0,
            psi_true=(self.sim.plant.psi if self._psi is None else self._psi).copy(),
            drag_handle=None,
            error=self._error,
            replay=self.run,
        )


def _holder(scenario: Scenario) -> Scenario:
    """The scenario a replay's never-stepped simulation is built from (a built-in law, no file loaded)."""
    return scenario.replace(controller="none") if is_controller_file(scenario.controller) else scenario


class ReplayTimeline(Timeline):
    """The timeline of a replay: the whole file, its cursor the playhead; no branching."""

    def __init__(self, runner: ReplayThread) -> None:
        super().__init__(runner)
        self.replay = runner

    @property
    def cursor(self) -> float | None:
        """The instant shown: the row at the playhead [s]."""
        return self.replay.shown

    def span(self) -> tuple[float, float] | None:
        return self.replay.span

    def scrub(self, t: float) -> float | None:
        """Pause and show the row at or before t."""
        self.replay.paused = True
        return self.replay.seek(t)

    def nudge(self, steps: int) -> float | None:
        """Pause and move `steps` rows along."""
        return self.scrub(self.replay.shown + steps * self.log_dt)

    def live(self) -> None:
        """A replay has no present to go back to: the playhead stays where it is."""

    def branch(self) -> None:
        raise ConfigError(NO_BRANCH)

    @property
    def can_branch(self) -> bool:
        return False

    def view(self, snap: Snapshot) -> View:
        """The row at the playhead and the windows ending there."""
        return View(snap, snap.t, self.runner, None)

    def readout(self, span: tuple[float, float]) -> str:
        """What the timeline shows: the playhead in the file."""
        name = literal(replay_name(self.replay.run))
        return (
            f"**replay** of {name}: t = {self.replay.shown:.2f} s of {span[1]:.2f} s · "
            f"drag to scrub · ← → one row ({self.log_dt:g} s) · space play / pause"
        )
