"""A sweep: many scenarios run on an engine (this process, local processes, a Dask cluster), one row each.

`with engine: run_sweep(tasks, engine, on_row=…, should_stop=…)` is the whole API: the CLI calls it with a
progress bar, the live app can call it from a background thread with a progress callback and a
stop flag. A run that fails is a row with its status (never a failed sweep); Ctrl-C or
`should_stop` ends the sweep with the rows done so far. Each run depends only on its task (the
scenario carries its own noise seed), so the rows are the same whatever the engine and the number
of workers; only `wall_s` and `worker` differ.
"""

from __future__ import annotations

import functools
import os
import socket
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any, Protocol

from app.errors import ConfigError
from app.model.robot import RobotModel, load_robot
from app.sim.controller_files import trust
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.sim.sweep_metrics import Metrics, Tolerances, run_metrics
from app.sim.sweep_space import Point


@dataclass(frozen=True)
class SweepTask:
    """One run of a sweep: its place in the table, the varied values, and what to simulate."""

    index: int  #: row number in point order
    point: Point  #: varied name -> value as text
    scenario: Scenario
    urdf: str | None = None  #: robot description (None: the paper's robot)
    tol: Tolerances = field(default_factory=Tolerances)
    keep_recording: bool = False  #: send the whole recording back (--runs-dir)
    refused: str | None = None  #: why the point's values make no valid scenario (the row is an error; nothing runs)
    #: The controller files the sweep's own command line named: the only files its runs may load
    #: (each run's process trusts them itself; a spawned or Dask worker starts trusting none).
    files: tuple[str, ...] = ()


class TaskList(Protocol):
    """What a sweep runs: tasks in point order, and how many (a list, or a `PlannedTasks`)."""

    def __len__(self) -> int: ...

    def __iter__(self) -> Iterator[SweepTask]: ...


@dataclass(frozen=True)
class PlannedTasks:
    """A sweep's tasks, each made when an engine takes it: a plan of 100 000 runs holds none of them.

    `points()` yields the points in order (app.sim.sweep_space.iter_points), `make(index, point)`
    turns one into its task; `size` is their number, counted without making them.
    """

    size: int
    points: Callable[[], Iterable[Point]]
    make: Callable[[int, Point], SweepTask]

    def __len__(self) -> int:
        return self.size

    def __iter__(self) -> Iterator[SweepTask]:
        return (self.make(i, point) for i, point in enumerate(self.points()))


@dataclass(frozen=True)
class SweepRow:
    """What came back from one run."""

    index: int
    point: Point
    status: str  #: ok | diverged | singular | joint_limit | error (the run raised or its worker died)
    message: str
    metrics: Metrics  #: empty for status error
    wall_s: float  #: wall time of the run [s]
    worker: str  #: host:pid of the process that ran it
    recording: Recording | None = None


@dataclass(frozen=True)
class SweepResult:
    """The rows done, in point order, and whether the sweep was cut short."""

    rows: list[SweepRow]
    interrupted: bool


class Engine(Protocol):
    """Runs a function over items somewhere; yields (item, result or the exception it raised)."""

    name: str

    def __enter__(self) -> Engine: ...

    def __exit__(self, *exc: object) -> None: ...

    def imap(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[Any, Any]]: ...

    def stop(self) -> None: ...


def worker_name() -> str:
    """host:pid of this process (the `worker` column)."""
    return f"{socket.gethostname()}:{os.getpid()}"


@functools.lru_cache(maxsize=8)
def _robot(urdf: str | None) -> RobotModel:
    return load_robot(urdf)


def run_task(task: SweepTask) -> SweepRow:
    """Simulate one task and measure it (runs in whichever process the engine chose)."""
    t0 = time.perf_counter()
    if task.refused is not None:
        return failed_row(task, ConfigError(task.refused))
    try:
        for path in task.files:
            trust(path)
        rec = Simulation(task.scenario, _robot(task.urdf)).run()
        metrics = run_metrics(rec, task.tol)
    except Exception as exc:  # a failed run is a row, never a failed sweep
        return failed_row(task, exc, time.perf_counter() - t0)
    return SweepRow(
        task.index,
        task.point,
        rec.status,
        rec.message,
        metrics,
        time.perf_counter() - t0,
        worker_name(),
        rec if task.keep_recording else None,
    )


def failed_row(task: SweepTask, exc: BaseException, wall_s: float = 0.0, worker: str = "") -> SweepRow:
    """The row of a run that raised (or whose worker died) instead of finishing."""
    message = f"{type(exc).__name__}: {exc}".strip()
    return SweepRow(task.index, task.point, "error", message, {}, wall_s, worker or worker_name())


def warm_up() -> None:
    """Compile or load the numba kernels in this process (once per worker, before its first run)."""
    run_task(SweepTask(-1, {}, Scenario(duration=0.002)))


def run_sweep(
    tasks: TaskList,
    engine: Engine,
    on_row: Callable[[SweepRow], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> SweepResult:
    """Run every task on an engine (entered: `with LocalEngine(2) as engine:`); on_row sees each row as it arrives.

    Rows arrive in completion order; the result holds them in point order.

    Ctrl-C (KeyboardInterrupt) or should_stop() returning True stops the engine and returns the
    rows done so far, with interrupted=True.
    """
    total = len(tasks)  # a PlannedTasks makes each task as the engine takes it
    rows: list[SweepRow] = []
    interrupted = False
    try:
        for task, outcome in engine.imap(run_task, tasks):
            row = outcome if isinstance(outcome, SweepRow) else failed_row(task, outcome, worker=engine.name)
            rows.append(row)
            if on_row is not None:
                on_row(row)
            if should_stop is not None and should_stop():
                interrupted = len(rows) < total
                break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if len(rows) < total:
            engine.stop()
    return SweepResult(sorted(rows, key=lambda r: r.index), interrupted)
