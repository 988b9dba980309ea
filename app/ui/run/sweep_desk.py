"""The live app's sweep: a small two-axis map run in the background, one per simulation.

A `SweepDesk` belongs to one simulation's `Commands` (open and presenter modes: the one every
browser watches, so every panel shows the same progress and map). `start` builds a grid over two
settings of the schema (`AXIS_SETTINGS`: the numeric ones with a command-line flag and a slider)
around the live scenario and runs it with `BackgroundSweep` on one worker *process*: the runs never
share the server's interpreter (and its GIL) with the live simulation and the render loop
(measured in docs/sweeps.md). A watcher thread tells the views (the Sweep tabs) about
progress and, at the end, draws the map once.
"""

from __future__ import annotations

import math
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg

from app.errors import ConfigError
from app.sim.forces import DragForce
from app.sim.scenario import Scenario
from app.sim.settings import SETTINGS, Setting
from app.sim.sweep import Engine, SweepRow, SweepTask
from app.sim.sweep_background import BackgroundSweep
from app.sim.sweep_engines import LocalEngine
from app.sim.sweep_metrics import METRICS
from app.sim.sweep_table import table_of
from app.sweep_figure import sweep_figure

#: The most runs one sweep of the live app may have (the CLI has no cap).
MAX_RUNS = 100
#: Points per axis the tab offers.
POINTS_RANGE = (2, 10)
#: Duration of each run the tab offers [s].
DURATION_RANGE = (1.0, 30.0)
#: What a map may show (the sweep table's numeric columns).
MAP_METRICS: tuple[str, ...] = (*METRICS, "converged")
#: Seconds between two progress reports to the views.
WATCH_PERIOD = 0.25
#: The map's size in the panel [in] (the figure's fonts are sized for it).
MAP_SIZE = (4.4, 4.0)
#: Why lab mode has no sweeps (docs/sweeps.md): its simulations fill the cores already.
LAB_REASON = (
    "Sweeps are off in lab mode: every student's simulation shares this server's cores, and a sweep's "
    "worker process would take one of them from everybody's real time. Run `mm-lab sweep` on your own machine."
)


def _sweepable(s: Setting) -> bool:
    """A number (or a gain given as one number) with a flag and a slider: its range is in the schema."""
    scalar = s.kind == "float" or (s.kind == "vector" and 1 in s.sizes)
    return scalar and s.flag is not None and s.tab is not None and s.scope == "scenario"


#: The settings a live sweep may vary, in the schema's order.
AXIS_SETTINGS: tuple[Setting, ...] = tuple(s for s in SETTINGS if _sweepable(s))


def axis_setting(label: str) -> Setting:
    """The sweepable setting with this GUI label (or field name); a ConfigError lists them."""
    for s in AXIS_SETTINGS:
        if label in (s.label, s.field):
            return s
    raise ConfigError(f"cannot sweep {label!r}; choose one of {[s.label for s in AXIS_SETTINGS]}")


@dataclass(frozen=True)
class SweepAxis:
    """One axis of the map: a setting and its values."""

    setting: Setting
    values: tuple[float, ...]

    @property
    def name(self) -> str:
        """The `--vary` name (the flag without its dashes), the sweep table's column."""
        return str(self.setting.flag).lstrip("-")

    def field_value(self, value: float) -> Any:
        """The Scenario field's value (a gain is a 1-tuple: a scalar x identity)."""
        return (value,) if self.setting.kind == "vector" else value


def make_axis(setting: Setting, lo: float, hi: float, points: int, log: bool) -> SweepAxis:
    """`points` values from lo to hi (evenly, or evenly in log), each checked against the setting."""
    if not all(math.isfinite(v) for v in (lo, hi)) or not lo < hi:
        raise ConfigError(f"{setting.label}: the range needs from < to, got {lo:g} .. {hi:g}")
    if not POINTS_RANGE[0] <= points <= POINTS_RANGE[1]:
        raise ConfigError(f"{setting.label}: {POINTS_RANGE[0]} to {POINTS_RANGE[1]} points, got {points}")
    if log and lo <= 0:
        raise ConfigError(f"{setting.label}: a log axis needs from > 0, got {lo:g}")
    raw = np.geomspace(lo, hi, points) if log else np.linspace(lo, hi, points)
    values = tuple(float(f"{v:.3g}") for v in raw)  # what the map's ticks show is what ran
    for v in values:
        setting.check((v,) if setting.kind == "vector" else v)
    if len(set(values)) < len(values):
        raise ConfigError(f"{setting.label}: {points} points do not fit in {lo:g} .. {hi:g} at 3 digits")
    return SweepAxis(setting, values)


@dataclass(frozen=True)
class Cell:
    """One finished run of the map: what it changed and what came out."""

    index: int
    overrides: dict[str, Any]  #: Scenario fields of this cell
    label: str  #: "K = 100, K_f = 0.005: 1.93 s"


class SweepView(Protocol):
    """What the desk tells a Sweep tab (any thread)."""

    def sweep_changed(self, desk: SweepDesk) -> None:
        """Progress, the end of a sweep, or a new one: re-read the desk."""
        ...


class SweepDesk:
    """One simulation's background sweep: start, stop, progress, the map, its cells; thread-safe."""

    def __init__(self, engine: Callable[[], Engine] = lambda: LocalEngine(1)) -> None:
        self._engine = engine
        self._lock = threading.Lock()
        self._views: weakref.WeakSet[Any] = weakref.WeakSet()
        self._job: BackgroundSweep | None = None
        self._busy = False  #: from start until the map is drawn
        self.disabled: str | None = None  #: why sweeps are off here (lab mode), or None
        self.base: Scenario | None = None  #: the live scenario the sweep started from
        self.axes: tuple[SweepAxis, SweepAxis] | None = None
        self.metric = "f_settle"
        self.duration = 0.0
        self.image: np.ndarray | None = None  #: the map (RGBA), once drawn
        self.cells: list[Cell] = []
        self.message = ""  #: one line: what the desk is doing or did
        self.version = 0  #: +1 at every change the views should show

    def add_view(self, view: SweepView) -> None:
        """Tell `view` about changes (held weakly: a closed panel drops out)."""
        self._views.add(view)

    @property
    def running(self) -> bool:
        """Whether a sweep is running (until its map is drawn)."""
        return self._busy

    def progress(self) -> tuple[int, int]:
        """(runs done, runs in the sweep); (0, 0) before the first."""
        job = self._job
        return (0, 0) if job is None else job.progress()

    def start(self, base: Scenario, x: SweepAxis, y: SweepAxis, metric: str, duration: float) -> int:
        """Run the map x × y of `metric` around `base` (each run `duration` s); returns the number of runs."""
        tasks = self._tasks(base, x, y, metric, duration)
        with self._lock:
            if self.running:
                raise ConfigError("a sweep is already running: stop it first")
            self.base, self.axes, self.metric, self.duration = base, (x, y), metric, duration
            self.image, self.cells = None, []
            self._busy = True
            self._job = job = BackgroundSweep(tasks, self._engine()).start()
            self.message = f"starting a worker process for {len(tasks)} runs of {duration:g} s…"
        threading.Thread(target=self._watch, args=(job,), name="mm-lab sweep watch", daemon=True).start()
        self._changed()
        return len(tasks)

    def _tasks(self, base: Scenario, x: SweepAxis, y: SweepAxis, metric: str, duration: float) -> list[SweepTask]:
        if self.disabled:
            raise ConfigError(self.disabled)
        if x.setting.field == y.setting.field:
            raise ConfigError(f"choose two different settings (both axes are {x.setting.label})")
        if metric not in MAP_METRICS:
            raise ConfigError(f"unknown metric {metric!r}; choose one of {list(MAP_METRICS)}")
        if not DURATION_RANGE[0] <= duration <= DURATION_RANGE[1]:
            raise ConfigError(f"each run lasts {DURATION_RANGE[0]:g} to {DURATION_RANGE[1]:g} s, got {duration:g}")
        runs = len(x.values) * len(y.values)
        if runs > MAX_RUNS:
            raise ConfigError(f"{runs} runs: the app's sweeps have at most {MAX_RUNS} (fewer points per axis)")
        if base.force == DragForce.name:
            raise ConfigError("a sweep cannot replay the drag handle: choose a force profile in the Force tab")
        run_base = base.replace(duration=duration)
        tasks: list[SweepTask] = []
        for vy in y.values:  # the first axis slowest, as in `mm-lab sweep`: here y, the map's rows
            for vx in x.values:
                fields = {x.setting.field: x.field_value(vx), y.setting.field: y.field_value(vy)}
                point = {x.name: f"{vx:g}", y.name: f"{vy:g}"}
                tasks.append(SweepTask(len(tasks), point, run_base.replace(**fields)))
        return tasks

    def stop(self) -> None:
        """Stop the sweep after the run in progress (the map shows the runs done)."""
        job = self._job
        if job is not None:
            job.stop()

    def _watch(self, job: BackgroundSweep) -> None:
        """Report progress until the sweep ends, then draw the map (this thread, not a callback's)."""
        shown = (-1, -1)
        while not job.join(WATCH_PERIOD):
            done, total = job.progress()
            if (done, total) != shown and done > 0:
                shown = (done, total)
                self.message = f"{done} of {total} runs done"
                self._changed()
        rows = job.rows()
        try:
            self._finish(job, rows)
        except Exception as exc:  # a figure that fails must not leave the tab 'running' forever
            self.message = f"the map could not be drawn: {type(exc).__name__}: {exc}"
        self._busy = False
        self._changed()

    def _finish(self, job: BackgroundSweep, rows: list[SweepRow]) -> None:
        if job.error:
            self.message = f"the sweep did not start: {job.error}"
            return
        stopped = job.result is not None and job.result.interrupted
        failed = sum(r.status != "ok" for r in rows)
        self.cells = [self._cell(r) for r in rows]
        self.image = self._draw(rows) if rows else None
        parts = [f"{len(rows)} runs done" + (" (stopped)" if stopped else "")]
        if failed:
            parts.append(f"{failed} stopped early (see the map)")
        self.message = "; ".join(parts) + ". Pick a cell below to load it."

    def _cell(self, row: SweepRow) -> Cell:
        assert self.axes is not None
        overrides: dict[str, Any] = {}
        words = []
        for axis in self.axes:
            value = float(row.point[axis.name])
            overrides[axis.setting.field] = axis.field_value(value)
            words.append(f"{axis.setting.label} = {value:g}")
        return Cell(row.index, overrides, ", ".join(words) + ": " + self._outcome(row))

    def _outcome(self, row: SweepRow) -> str:
        if row.status != "ok":
            return row.status.replace("_", " ")
        value = row.metrics.get(self.metric)
        if value is None:
            return f"> {self.duration:g} s" if self.metric == "f_settle" else "—"
        if isinstance(value, bool):
            return "converged" if value else "not converged"
        unit = " s" if self.metric == "f_settle" else (" N" if self.metric == "f_err_final" else " m")
        return f"{value:.3g}{unit}"

    def _draw(self, rows: list[SweepRow]) -> np.ndarray:
        """The map as an RGBA image (app.sweep_figure, the CLI's --figure, at the panel's size)."""
        assert self.axes is not None and self.base is not None
        x, y = self.axes
        names = (x.name, y.name)
        record = {"scenario": self.base.replace(duration=self.duration).to_dict(), "runs": len(rows)}
        paper = Scenario()
        marks: dict[str, float | str | None] = {}
        for axis in self.axes:
            value = getattr(paper, axis.setting.field)
            marks[axis.name] = float(value[0] if isinstance(value, tuple) else value)
        labels = {a.name: f"{a.setting.label}{a.setting.unit_suffix}" for a in self.axes}
        title = f"{len(rows)} runs of {self.duration:g} s, {self.base.controller} controller"
        fig = sweep_figure(table_of(rows, names, record), self.metric, marks, labels, title, size=MAP_SIZE)
        canvas = fig.canvas
        assert isinstance(canvas, FigureCanvasAgg)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba()).copy()

    def _changed(self) -> None:
        self.version += 1
        for view in list(self._views):
            view.sweep_changed(self)
