"""The simulation thread of the live app: it owns the Simulation and steps it at real time x speed.

A SimThread runs in a thread of its own, or, in lab mode, is one of many that a single `Pacer`
thread ticks in turn (one thread per student made the threads fight over Python's GIL: the
render loop, which needs it most, then got it least; benchmarks/bench_lab.py).

Nothing else touches the Simulation. GUI callbacks set flags (`paused`, `speed`, the drag target)
or post commands (`update`, `load`, `reset`, `step`, `query`) that this thread applies between two
`advance` calls; the render loop reads the latest `Snapshot` (swapped atomically) and the
recorder's windows (the Recorder is thread-safe). So a slow browser never slows the physics and a
long physics chunk never blocks a callback.
"""

from __future__ import annotations

import math
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from dataclasses import replace
from queue import Empty, SimpleQueue
from typing import Any, Protocol, TypeVar

import numpy as np

from app.errors import MMLabError
from app.model.robot import RobotModel
from app.sim.forces import DragForce, DragSpring, SharedForce
from app.sim.history import ring_rows
from app.sim.recorder import COLUMN_INDEX
from app.sim.scenario import Scenario
from app.sim.settings import setting
from app.sim.simulation import Simulation
from app.ui.run.snapshot import Snapshot, newest_row, stall_text, twin_snapshot

T = TypeVar("T")

#: Wall-clock period of the pacing loop [s]; the drag spring is re-evaluated at least this often.
TICK = 0.01
#: Wall-clock period while nothing runs [s].
IDLE_TICK = 0.1
#: Longest stretch of simulated time one tick may integrate [s]: a thread stalled longer drops
#: time (the measured real-time factor shows it) instead of freezing the UI to catch up. Catching
#: up 0.5 s takes ~10 ms of compute; stalls that long happen when many browsers connect at once.
MAX_TICK_SIM = 0.5
#: Wall time one tick may spend in a controller file's worker [s]: a slow file then still answers
#: Pause, Reset and a change of controller within about this (a compiled law never comes close).
TICK_BUDGET = 0.05
#: A running simulation whose last snapshot is older than this [s] is shown as not advancing.
STALL_SECONDS = 1.5
#: Longest a tick spends applying posted commands [s] (at least one is applied): a flood of commands
#: from one browser (5000 Steps, Resets) lags that browser's own run, not the other seats' (lab mode's
#: Pacer ticks every seat in turn). The rest wait for the next tick, in order.
DRAIN_BUDGET = 0.004
#: Rolling log kept for the live plots, trails and the timeline [s] (at least this; at most twice).
LIVE_LOG_SECONDS = 60.0
#: Playback speeds the Run panel offers (real time x speed).
#: The speed the sim thread accepts, as declared (app.sim.settings).
SPEED_RANGE = (setting("speed").lo, setting("speed").hi)

_X_EE, _Y_EE = COLUMN_INDEX["x_ee"], COLUMN_INDEX["y_ee"]


class Ticker(Protocol):
    """One thread that steps many SimThreads (app.ui.run.pacer.Pacer); a SimThread given one has no thread."""

    def add(self, runner: SimThread) -> None:
        """Step `runner` from now on."""
        ...

    def remove(self, runner: SimThread, timeout: float = 2.0) -> None:
        """Stop stepping `runner`."""
        ...


class SimThread:
    """Runs a Simulation in a daemon thread at real time x speed; thread-safe to command."""

    def __init__(
        self, scenario: Scenario, *, tick: float = TICK, robot: RobotModel | None = None, pacer: Ticker | None = None
    ) -> None:
        self.sim = Simulation(scenario, robot, max_rows=ring_rows(LIVE_LOG_SECONDS, scenario.log_dt))
        #: A second closed loop under another controller, stepped in lockstep with `sim` and pushed by
        #: the same force (so a class sees, say, no compensation beside Theorem 3); None: no twin.
        self.twin: Simulation | None = None
        self._twin_overrides: dict[str, Any] = {}  #: Scenario fields the twin keeps its own (a sweep cell)
        self.tick = tick
        self._paused = False
        self._waiting = False
        self.spring = DragSpring()
        self._speed = 1.0
        self._drag: np.ndarray | None = None
        self._drag_offset = (0.0, 0.0)
        self._commands: SimpleQueue[Callable[[], None]] = SimpleQueue()
        self._wake = threading.Event()
        self._halt = threading.Event()
        self._generation = 0
        self._error: str | None = None
        self._history: deque[tuple[float, float]] = deque(maxlen=int(1.0 / tick) + 1)
        self._owed = 0.0  #: simulated time due [s]
        self._last = time.perf_counter()
        self._pacer = pacer
        self._thread = None if pacer else threading.Thread(target=self._run, name="mm-lab-sim", daemon=True)
        self.on_pull: Callable[[], None] | None = None  #: called once a snapshot holds a new pull (RenderLoop.nudge)
        self._pulls = self._pulls_shown = 0  #: drag()s with a handle (one writer), and as of the last snapshot
        self.snapshot = self._make_snapshot(0.0)

    # -- life cycle ----------------------------------------------------------------------------
    @property
    def pacer(self) -> Ticker | None:
        """The thread that steps this one with others (lab mode), or None: a thread of its own."""
        return self._pacer

    def start(self) -> None:
        """Start stepping (idempotent)."""
        if self._pacer is not None:
            self._last = time.perf_counter()
            self._pacer.add(self)
        elif self._thread is not None and not self._thread.is_alive():
            self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop stepping and wait until no step is in progress (at most `timeout` seconds)."""
        self._halt.set()
        self._wake.set()
        if self._pacer is not None:
            self._pacer.remove(self, timeout)
        elif self._thread is not None and self._thread.is_alive():
            self._thread.join(timeout)

    # -- flags (atomic attribute writes; each wakes the thread) ---------------------------------
    @property
    def paused(self) -> bool:
        """Paused by the user."""
        return self._paused

    @paused.setter
    def paused(self, value: bool) -> None:
        self._paused = bool(value)
        self._wake.set()

    @property
    def waiting(self) -> bool:
        """Held while no browser watches (set by the server)."""
        return self._waiting

    @waiting.setter
    def waiting(self, value: bool) -> None:
        self._waiting = bool(value)
        self._wake.set()

    @property
    def speed(self) -> float:
        """Requested real-time factor, clipped to SPEED_RANGE."""
        return self._speed

    @speed.setter
    def speed(self, value: float) -> None:
        if not math.isfinite(value):
            raise MMLabError(f"speed must be a finite number, got {value}")
        self._speed = float(np.clip(value, *SPEED_RANGE))

    def drag(self, p_handle: np.ndarray | tuple[float, ...] | None, offset: np.ndarray | None = None) -> None:
        """Anchor the drag spring at p_handle (world x, y[, z]); None releases it (force -> 0). `offset`:
        where it was grabbed, from the end-effector (drawn only: the spring pulls the same)."""
        if offset is not None:
            self._drag_offset = (float(offset[0]), float(offset[1]))
        self._drag = None if p_handle is None else np.array(p_handle, dtype=float)[:2]
        if p_handle is None:
            self.post(self._release)
        else:
            self._pulls += 1  # announced once a snapshot holds it (on_pull)
            self._wake.set()  # a tick now: the pull is in the next snapshot, not up to TICK later

    # -- commands (applied in the sim thread between two advances) -----------------------------
    def post(self, command: Callable[[], None]) -> None:
        """Run `command` in the sim thread before its next advance."""
        self._commands.put(command)
        self._wake.set()

    @property
    def backlog(self) -> int:
        """Commands posted and not applied yet (app.ui.run.commands refuses new ones past a limit)."""
        return self._commands.qsize()

    def query(self, fn: Callable[[Simulation], T], timeout: float = 5.0) -> T:
        """fn(simulation) evaluated in the sim thread; blocks the caller (tests, never callbacks)."""
        future: Future[T] = Future()

        def run() -> None:
            try:
                future.set_result(fn(self.sim))
            except BaseException as exc:  # handed to the caller
                future.set_exception(exc)

        self.post(run)
        return future.result(timeout)

    def update(self, scenario: Scenario) -> None:
        """New settings from now on, state kept (gains, controller, force, plant)."""
        self.post(lambda: self._configure(scenario))

    def load(self, scenario: Scenario) -> None:
        """New settings and back to their initial state (a lesson)."""

        def run() -> None:
            self._configure(scenario)
            self._reset()

        self.post(run)

    def reset(self) -> None:
        """Back to the scenario's initial state at t = 0."""
        self.post(self._reset)

    def step(self, seconds: float) -> None:
        """Advance `seconds` of simulated time now (used while paused)."""

        def run() -> None:
            self._advance(max(1, round(seconds / self.sim.scenario.dt)))

        self.post(run)

    def compare(self, controller: str | None, overrides: Mapping[str, Any] | None = None) -> None:
        """Run a twin under `controller` beside this simulation, both from t = 0; None removes it.

        `overrides`: Scenario fields the twin keeps whatever this simulation's are (a sweep cell's
        gains, say); a twin that overrides the force has a force of its own, else it shares this one's.
        """
        keep = dict(overrides or {})

        def run() -> None:
            self._twin_overrides = keep
            self.twin = None if controller is None else self._make_twin(controller)
            self._reset()

        self.post(run)

    # -- the thread ----------------------------------------------------------------------------
    def _make_twin(self, controller: str) -> Simulation:
        sim = self.sim
        scenario = sim.scenario.replace(controller=controller, **self._twin_overrides)
        own_force = any(name.startswith("force") for name in self._twin_overrides)
        shared = None if own_force else SharedForce(lambda: self.sim.force)
        return Simulation(scenario, sim.robot, force=shared, max_rows=sim.recorder.max_rows)

    def _configure(self, scenario: Scenario) -> None:
        self.sim.update(scenario)
        twin = self.twin
        if twin is not None:
            twin.update(scenario.replace(controller=twin.scenario.controller, **self._twin_overrides))

    def _reset(self) -> None:
        self.sim.reset()
        if self.twin is not None:
            self.twin.reset()
        self._generation += 1
        self._history.clear()
        if isinstance(self.sim.force, DragForce):
            self.sim.force.set((0.0, 0.0))

    def _release(self) -> None:
        if isinstance(self.sim.force, DragForce):
            self.sim.force.set((0.0, 0.0))

    def _apply_spring(self) -> None:
        """Set the external force from the handle before each chunk (the sim thread's job)."""
        p_handle = self._drag
        force = self.sim.force
        if p_handle is None or not isinstance(force, DragForce):
            return
        row = self.sim.recorder.last()
        if row is None:
            return
        force.set(self.spring.force(p_handle, row[[_X_EE, _Y_EE]]))

    def _advance(self, n_steps: int, budget: float | None = None) -> int:
        """Up to n_steps of dt (fewer once `budget` [s] is spent in a file's worker); while the handle
        is held, in chunks of one log period, the spring updated before each. Returns the steps done."""
        chunk = self.sim.log_every if self._drag is not None else n_steps
        end = None if budget is None else time.perf_counter() + budget
        done = 0
        while done < n_steps and self.sim.running:
            left = None if end is None else end - time.perf_counter()
            if left is not None and left <= 0:
                break
            self._apply_spring()
            did = self.sim.advance(min(chunk, n_steps - done), left)
            if did == 0:
                break
            twin = self.twin
            if twin is not None and twin.running:
                twin.advance(did)  # after `sim`: a drag force set for this chunk pushes both
            done += did
        return done

    @property
    def blocking(self) -> bool:
        """Whether a tick may wait on a controller file's worker (lab mode ticks it off the Pacer's thread)."""
        twin = self.twin
        return self.sim.student is not None or (twin is not None and twin.student is not None)

    def current(self) -> Snapshot:
        """The latest snapshot, marked as not advancing when a run that should move has not for STALL_SECONDS."""
        snap = self.snapshot
        if snap.paused or snap.stop is not None or self.waiting or snap.replay is not None:
            return snap
        age = time.perf_counter() - snap.published
        if age < STALL_SECONDS:
            return snap
        return replace(snap, stall=stall_text((self.sim, self.twin), self.blocking, age, TICK), rtf=0.0)

    def _drain_commands(self, budget: float = DRAIN_BUDGET) -> None:
        deadline = time.perf_counter() + budget
        while time.perf_counter() < deadline:
            try:
                command = self._commands.get_nowait()
            except Empty:
                return
            try:
                command()
                self._error = None
            except MMLabError as exc:
                self._error = str(exc)
            except BaseException as exc:  # the thread must survive any command
                traceback.print_exc()
                self._error = f"internal error: {exc!r}"

    def _run(self) -> None:
        while not self._halt.is_set():
            try:
                delay = self.tick_once()
            except BaseException:  # the thread must survive anything, and say so on the status line
                traceback.print_exc()
                delay = IDLE_TICK
            # Idle (paused, stopped, nobody watching): tick slowly; a command wakes the thread.
            self._wake.wait(delay)
            self._wake.clear()

    def tick_once(self) -> float:
        """Apply the commands, integrate the time due, publish a snapshot; returns the delay to the next tick [s]."""
        self._drain_commands()
        now = time.perf_counter()
        active = not (self.paused or self.waiting) and self.sim.running
        if active:
            dt = self.sim.scenario.dt
            self._owed = min(self._owed + (now - self._last) * self._speed, MAX_TICK_SIM * max(1.0, self._speed))
            n = int(self._owed / dt + 1e-9)
            if n > 0:
                done = n
                try:
                    done = self._advance(n, TICK_BUDGET)
                except BaseException as exc:
                    traceback.print_exc()
                    self._error = f"internal error while stepping: {exc!r}"
                    self.paused = True
                # Steps a slow file did not get to stay owed (capped above): the measured rate shows it.
                self._owed -= (done if self.sim.running else n) * dt
        else:
            self._owed = 0.0
            self._history.clear()
        self._last = now
        self._history.append((now, self.sim.t))
        pulls = self._pulls
        self.snapshot = self._make_snapshot(self._measured_rtf() if active else 0.0)
        if pulls != self._pulls_shown and self.on_pull is not None:
            self.on_pull()
        self._pulls_shown = pulls
        spent = time.perf_counter() - now
        if self.backlog:  # commands left over by the drain budget: the next tick soon, even while idle
            return max(0.0, self.tick - spent)
        return max(0.0, (self.tick if active else IDLE_TICK) - spent)

    def _measured_rtf(self) -> float:
        if len(self._history) < 2:
            return 0.0
        (w0, t0), (w1, t1) = self._history[0], self._history[-1]
        return (t1 - t0) / (w1 - w0) if w1 > w0 else 0.0

    def _make_snapshot(self, rtf: float) -> Snapshot:
        sim = self.sim
        return Snapshot(
            t=sim.t,
            row=newest_row(sim),
            scenario=sim.scenario,
            paused=self.paused or not sim.running,
            stop=sim.stop,
            speed=self._speed,
            rtf=rtf,
            generation=self._generation,
            psi_true=sim.plant.psi.copy(),
            drag_handle=None if self._drag is None else self._drag.copy(),
            drag_offset=self._drag_offset,
            error=self._error,
            twin=twin_snapshot(self.twin, self._twin_overrides),
            published=time.perf_counter(),
        )
