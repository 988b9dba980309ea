"""The timeline of one live session: look at any recorded instant, and branch the run from it.

The rolling log (`LIVE_LOG_SECONDS`, at least 60 s at the log rate) is the history. A `Timeline`
holds where every view of the session looks: the present (live), or a `cursor` at a recorded row
while the run is paused. `view` turns the simulation's snapshot into what the scene and the charts
draw at that instant: the row at the cursor (robot, arrows, camera), the windows ending there
(trails, every chart), the twin there too. Play drops the cursor (the views go live again).

`branch` ("resume from here") restarts the simulation from the state at the cursor with the
current settings (`app.sim.history.branch`, in the sim thread); the rows it had after that instant,
the original continuation, are kept and drawn as the translucent twin until the next reset (or
lesson, or compare choice). With a comparison twin running, the twin is rewound too and the
original continuation is not drawn (the twin's place is taken).
"""

from __future__ import annotations

import dataclasses
import threading
from dataclasses import dataclass

import numpy as np

from app.errors import ConfigError
from app.sim import history
from app.sim.recorder import COLUMN_INDEX, DRAWN_COLUMNS, TIME_TOL, Recorder
from app.ui.run.sim_thread import SimThread
from app.ui.run.snapshot import Snapshot, TwinSnapshot

#: The twin's controller label while it shows the original continuation of a branch.
ORIGINAL = "original continuation"
#: What the timeline's readout says while the views show the present.
LIVE_TEXT = "**at the present** · drag the timeline back to rewind (it pauses); Play returns here"


@dataclass(frozen=True)
class Ghost:
    """The original continuation of a branched run: its rows from the first branch point on."""

    rows: Recorder  #: a plain (not rolling) log
    branched_at: float  #: the latest branch point [s]
    label: str = ORIGINAL  #: what the status line calls the twin
    note: str | None = None  #: the timeline's line about it (None: "branched at ...")

    @property
    def start(self) -> float:
        """Its first row's time [s] (rows before it are the run's own history)."""
        span = self.rows.span()
        return span[0] if span is not None else float("inf")


class View:
    """What the session's views draw this frame: `snap` at the instant shown, and the windows ending there."""

    def __init__(self, snap: Snapshot, cursor: float | None, runner: SimThread, ghost: Ghost | None) -> None:
        self.snap = snap
        self.cursor = cursor
        self._recorder = runner.sim.recorder
        self._ghost = ghost  # the twin drawn is the ghost; else a comparison twin, or none
        self._twin = snap.twin.recorder if snap.twin is not None and ghost is None else None

    @property
    def held(self) -> float | None:
        """The instant shown while the views stand still (paused at a cursor), else None."""
        return self.cursor if self.snap.paused else None

    def windows(self, seconds: float) -> tuple[np.ndarray, np.ndarray | None]:
        """(the run's rows, the twin's or the original continuation's rows) of the `seconds` up to the instant."""
        rows = self._recorder.window(seconds, self.cursor)
        if self._twin is not None:
            return rows, self._twin.window(seconds, self.cursor)
        if self._ghost is None:
            return rows, None
        ghost = self._ghost
        t_end = float(rows[-1, 0]) if rows.shape[0] else 0.0
        shared = rows[rows[:, 0] < ghost.start - TIME_TOL]  # before the branch: one history
        if t_end < ghost.start - TIME_TOL:
            return rows, shared
        return rows, np.concatenate([shared, ghost.rows.window(seconds, t_end)])


class Timeline:
    """Where one session's views look in its history, and branching from there; thread-safe.

    GUI callbacks call `scrub`, `nudge`, `live` and `branch`; the render loop calls `view`.
    """

    def __init__(self, runner: SimThread) -> None:
        self.runner = runner
        self._lock = threading.Lock()
        self._cursor: float | None = None
        self._ghost: Ghost | None = None
        self._generation = runner.snapshot.generation

    # -- state -------------------------------------------------------------------------------------
    @property
    def cursor(self) -> float | None:
        """The recorded instant shown [s], or None: the present."""
        return self._cursor

    @property
    def ghost(self) -> Ghost | None:
        """The original continuation after a branch, or None."""
        return self._ghost

    def span(self) -> tuple[float, float] | None:
        """(oldest, newest) recorded instants [s], or None before the first row."""
        return self.runner.sim.recorder.span()

    @property
    def log_dt(self) -> float:
        """One step along the timeline [s]."""
        return float(self.runner.sim.scenario.log_dt)

    @property
    def can_branch(self) -> bool:
        """Whether "Resume from here" is offered (a replay has no state to resume from)."""
        return True

    def readout(self, span: tuple[float, float]) -> str:
        """What the timeline shows, one or two lines of markdown."""
        cursor = self._cursor
        if cursor is None:
            text = LIVE_TEXT
        else:
            text = (
                f"**viewing t = {cursor:.2f} s** of {span[1]:.2f} s · ← → one step of {self.log_dt:g} s · "
                "*Resume from here* branches · Play returns to the present"
            )
        ghost = self._ghost
        if ghost is not None and ghost.note is not None:
            text += f"  \n{ghost.note}"
        elif ghost is not None:
            text += (
                f"  \n**branched** at t = {ghost.branched_at:.2f} s: the translucent robot is the original "
                "continuation (until Reset)"
            )
        return text

    def keep_recording(self, rows: np.ndarray, label: str, note: str) -> None:
        """Draw these recorded rows as the translucent twin, in step with the run, until the next reset."""
        log = Recorder()
        log.extend(rows)
        with self._lock:
            self._ghost = Ghost(log, float(rows[0, 0]), label, note)

    # -- commands (GUI callbacks) ------------------------------------------------------------------
    def scrub(self, t: float) -> float | None:
        """Pause and show the recorded instant at or before t (clamped to the history); returns it."""
        row = self.runner.sim.recorder.at(float(t))
        with self._lock:
            self.runner.paused = True  # before the cursor: `view` keeps a cursor while paused
            self._cursor = None if row is None else float(row[0])
            return self._cursor

    def nudge(self, steps: int) -> float | None:
        """Pause and move `steps` log steps along the timeline (from the present if live)."""
        base = self._cursor
        if base is None:
            span = self.span()
            base = span[1] if span is not None else 0.0
        return self.scrub(base + steps * self.log_dt)  # `at` takes the row within TIME_TOL

    def live(self) -> None:
        """Show the present again (it stays paused if it was)."""
        with self._lock:
            self._cursor = None

    def branch(self) -> None:
        """Resume from the instant shown: the run restarts from its recorded state there, with the
        current settings, and runs; the original continuation becomes the translucent twin."""
        t = self._cursor
        span = self.span()
        if t is None or span is None or t >= span[1] - TIME_TOL:
            raise ConfigError("drag the timeline to an earlier instant first, then resume from there")
        self.runner.post(lambda: self._branch(t))

    def _branch(self, t: float) -> None:
        """In the sim thread: restart the run (and a comparison twin) at t; keep the original's rows."""
        runner = self.runner
        continuation = history.branch(runner.sim, t)
        twin = runner.twin
        if twin is not None:
            last = twin.recorder.last()
            if last is not None and last[0] >= t - TIME_TOL:  # a twin that stopped earlier stays stopped
                history.branch(twin, t)
        else:
            self._keep_original(continuation, t)
        runner.paused = False  # the snapshot published after this tick is the branch's: `view` goes live then

    def _keep_original(self, continuation: np.ndarray, t: float) -> None:
        """The original continuation: the rows after t, before those of an earlier branch's original."""
        ghost = self._ghost
        rows = continuation
        if ghost is not None:
            older = ghost.rows.array()
            rows = np.concatenate([continuation[continuation[:, 0] < ghost.start - TIME_TOL], older])
        log = Recorder()
        log.extend(rows)
        kept = Ghost(log, t) if ghost is None else Ghost(log, t, ghost.label, ghost.note)  # a recording stays one
        with self._lock:
            self._ghost = kept if rows.shape[0] else ghost

    # -- the render loop ---------------------------------------------------------------------------
    def view(self, snap: Snapshot) -> View:
        """The snapshot as the views draw it: at the cursor (while paused), with the original as the twin."""
        with self._lock:
            if snap.generation != self._generation:  # reset, lesson, compare: a new history
                self._generation, self._cursor, self._ghost = snap.generation, None, None
            if not (snap.paused or self.runner.paused):  # playing again: back to the present
                self._cursor = None
            cursor, ghost = self._cursor, self._ghost
        if snap.twin is not None:
            ghost = None
        t = snap.t if cursor is None else cursor
        if cursor is not None:
            row = self.runner.sim.recorder.at(cursor)
            twin = snap.twin
            if twin is not None:
                twin_row = twin.recorder.at(cursor)
                twin = dataclasses.replace(twin, row=twin.row if twin_row is None else twin_row)
            shown = snap.row if row is None else row
            snap = dataclasses.replace(snap, t=cursor, row=shown, drag_handle=None, twin=twin)
        if ghost is not None:
            original = self._ghost_snapshot(ghost, t)
            # a branch that has not left its original: no twin yet (a kept recording is shown, as announced)
            if ghost.label != ORIGINAL or not _coincide(original.row, snap.row):
                snap = dataclasses.replace(snap, twin=original)
        return View(snap, cursor, self.runner, ghost)

    def _ghost_snapshot(self, ghost: Ghost, t: float) -> TwinSnapshot:
        """The original continuation at time t (before it began: the run's own row; after it ended: its last)."""
        source = ghost.rows if t >= ghost.start - TIME_TOL else self.runner.sim.recorder
        row = source.at(t)
        assert row is not None  # a ghost has rows, and so has the run it branched from
        return TwinSnapshot(controller=ghost.label, row=row, stop=None, recorder=ghost.rows)


#: What a twin draws; a twin within COINCIDE of the run (a branch with unchanged settings replays
#: the original exactly) would sit on the robot and only tint it [m, rad].
_DRAWN = [COLUMN_INDEX[name] for name in DRAWN_COLUMNS]
COINCIDE = 1e-9


def _coincide(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two rows draw the same robot (the twin would only tint the run)."""
    return bool(np.allclose(a[_DRAWN], b[_DRAWN], atol=COINCIDE, rtol=0.0))
