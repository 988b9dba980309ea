"""What a run publishes after every tick: its `Snapshot` (and its twin's), read by everything that shows it.

A `SimThread` (app.ui.run.sim_thread) makes a new, frozen snapshot after each tick and swaps it in
atomically; the scene, the plots, the status line and the seats read only snapshots and the
recorders' windows, never the Simulation.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.sim.recorder import COLUMN_INDEX, Recorder
from app.sim.recording_io import SavedRun
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation, StopReason


@dataclass(frozen=True)
class TwinSnapshot:
    """The comparison twin: the same scenario and force under another controller (or a sweep cell's settings)."""

    controller: str
    row: np.ndarray  #: its newest recorder row (COLUMNS)
    stop: StopReason | None  #: why it stopped, or None
    recorder: Recorder  #: its rolling log (thread-safe reads), for trails and the comparison chart
    overrides: Mapping[str, Any] = field(default_factory=dict)  #: Scenario fields it keeps its own (a sweep cell)


@dataclass(frozen=True)
class Snapshot:
    """What the render loop needs of the simulation, published after every tick."""

    t: float  #: simulation time [s]
    row: np.ndarray  #: the newest recorder row (COLUMNS)
    scenario: Scenario
    paused: bool  #: paused by the user (or by a stop)
    stop: StopReason | None  #: why the run stopped, or None
    speed: float  #: requested real-time factor
    rtf: float  #: measured real-time factor (simulated s per wall s over ~1 s)
    generation: int  #: +1 at every reset/load, so views can drop their trails
    psi_true: np.ndarray  #: the plant's Psi (for the Psi_hat / Psi plot)
    drag_handle: np.ndarray | None  #: where the spring is anchored (x, y), or None: not held
    error: str | None  #: the last command that failed, for the status line
    twin: TwinSnapshot | None = None  #: the comparison twin, when one runs
    replay: SavedRun | None = None  #: the recording these rows come from (`app.ui.run.replay`), or None: a live run
    published: float = 0.0  #: time.perf_counter() when it was made
    stall: str | None = None  #: why a run that should advance does not (`SimThread.current`), or None
    drag_offset: tuple[float, float] = (0.0, 0.0)  #: the point grabbed − the end-effector (x, y) [m]


def newest_row(sim: Simulation) -> np.ndarray:
    """The simulation's newest recorder row (COLUMNS), zeros before the first."""
    row = sim.recorder.last()
    return row if row is not None else np.zeros(len(COLUMN_INDEX))


def twin_snapshot(twin: Simulation | None, overrides: Mapping[str, Any]) -> TwinSnapshot | None:
    """The comparison twin as the views see it, or None: no twin."""
    if twin is None:
        return None
    return TwinSnapshot(
        controller=twin.scenario.controller,
        row=newest_row(twin),
        stop=twin.stop,
        recorder=twin.recorder,
        overrides=overrides,
    )


def stall_text(sims: Iterable[Simulation | None], blocking: bool, age: float, tick: float) -> str:
    """Why a run that should advance has not for `age` [s]: a controller file's call that has not returned
    (its name and limit), a slow file (`blocking`: a tick of `tick` [s] waits on a worker), or nothing known."""
    for sim in sims:
        worker = None if sim is None else sim.worker
        busy = None if worker is None else worker.busy_for()
        if busy is not None and busy[0] >= 1.0:
            limit = worker.supervision.call_seconds if worker is not None else 0.0
            name = Path(sim.scenario.controller).name if sim is not None else ""
            return f"{busy[1]} of {name} has not returned for {busy[0]:.1f} s (the limit is {limit:g} s)"
    if blocking:
        return f"one tick ({1000 * tick:.0f} ms simulated) has taken {age:.1f} s so far: the file is slow"
    return f"the simulation has not advanced for {age:.1f} s"
