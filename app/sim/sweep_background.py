"""A sweep in a background thread: progress to poll, rows as they come, a stop that is honoured between runs.

For the live app's Sweep tab: `BackgroundSweep(tasks, LocalEngine(1)).start()`, then read
`progress()` and `rows()` from the UI loop (never blocking it) and call `stop()` from a button.
A LocalEngine keeps the runs in another process, so the live simulation's thread is not slowed by
them (a SerialEngine would share this process with it).
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

from app.sim.sweep import Engine, SweepResult, SweepRow, SweepTask, run_sweep


class BackgroundSweep:
    """Runs `tasks` on `engine` in a daemon thread; every method is safe to call from any thread."""

    def __init__(self, tasks: Sequence[SweepTask], engine: Engine) -> None:
        self._tasks = list(tasks)
        self._engine = engine
        self._lock = threading.Lock()
        self._rows: list[SweepRow] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mm-lab sweep", daemon=True)
        self.result: SweepResult | None = None  #: set when the sweep has ended (done or stopped)
        self.error: str | None = None  #: why the engine could not start (e.g. no scheduler), if so

    def start(self) -> BackgroundSweep:
        """Begin; returns at once."""
        self._thread.start()
        return self

    def _add(self, row: SweepRow) -> None:
        with self._lock:
            self._rows.append(row)

    def _run(self) -> None:
        try:
            with self._engine:
                self.result = run_sweep(self._tasks, self._engine, on_row=self._add, should_stop=self._stop.is_set)
        except Exception as exc:  # the engine did not start: say so, never kill the caller
            self.error = f"{type(exc).__name__}: {exc}"
            self.result = SweepResult(self.rows(), interrupted=True)

    def progress(self) -> tuple[int, int]:
        """(runs done, runs in the sweep)."""
        with self._lock:
            return len(self._rows), len(self._tasks)

    def rows(self) -> list[SweepRow]:
        """The rows done so far, in point order."""
        with self._lock:
            return sorted(self._rows, key=lambda r: r.index)

    def stop(self) -> None:
        """Stop after the run that finishes next (the rows done are kept)."""
        self._stop.set()

    def join(self, timeout: float | None = None) -> bool:
        """Wait for the end; True if it has ended."""
        self._thread.join(timeout)
        return not self._thread.is_alive()
