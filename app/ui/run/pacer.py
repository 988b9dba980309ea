"""Pacer: one thread stepping many SimThreads in turn (lab mode: a thread per student would not scale).

A seat that runs a controller file ticks in a pool thread instead: its tick mostly waits on the
file's worker process (`app.sim.supervisor`, GIL released), and a file that is slow or stuck must
hold up its own seat only. Such a seat is skipped while its last tick is still running.
"""

from __future__ import annotations

import contextlib
import threading
import time
import traceback
from concurrent.futures import Future, ThreadPoolExecutor

from app.ui.run.sim_thread import TICK, SimThread

#: Pool threads for seats that run a controller file (a stuck file holds one for up to its call limit).
FILE_SEAT_THREADS = 64


def tick_safely(runner: SimThread) -> None:
    """One tick; nothing it raises (a KeyboardInterrupt raised in a file included) stops the caller's thread."""
    try:
        runner.tick_once()
    except BaseException:
        traceback.print_exc()


class Pacer:
    """One thread that ticks many SimThreads in turn every `period` seconds (lab mode)."""

    def __init__(self, period: float = TICK) -> None:
        self.period = period
        self._runners: list[SimThread] = []
        self._lock = threading.Lock()  #: guards the list
        self._busy = threading.Lock()  #: held while a runner ticks
        self._halt = threading.Event()
        self._thread: threading.Thread | None = None
        self.lag = 0.0  #: how far the last round ran over its period [s] (0: on time)
        self._pool: ThreadPoolExecutor | None = None
        self._pending: dict[SimThread, Future[None]] = {}  #: file seats' ticks in the pool

    def add(self, runner: SimThread) -> None:
        """Tick `runner` from now on (starts the thread on first use)."""
        with self._lock:
            if runner not in self._runners:
                self._runners = [*self._runners, runner]
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="mm-lab-pacer", daemon=True)
                self._thread.start()

    def remove(self, runner: SimThread, timeout: float = 2.0) -> None:
        """Stop ticking `runner`; returns once it is not being ticked."""
        with self._lock:
            self._runners = [r for r in self._runners if r is not runner]
        if self._busy.acquire(timeout=timeout):  # a tick in progress may still be on it
            self._busy.release()
        pending = self._pending.pop(runner, None)
        if pending is not None:
            with contextlib.suppress(Exception):  # timed out: that tick ends within its worker's limit
                pending.result(timeout)

    def __len__(self) -> int:
        return len(self._runners)

    def stop(self, timeout: float = 2.0) -> None:
        """End the thread."""
        self._halt.set()
        if self._thread is not None:
            self._thread.join(timeout)
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)

    def _run(self) -> None:
        while not self._halt.is_set():
            start = time.perf_counter()
            self._round()
            spent = time.perf_counter() - start
            self.lag = max(0.0, spent - self.period)
            self._halt.wait(max(0.0, self.period - spent))

    def _round(self) -> None:
        """Tick every runner once (its own function: no local keeps a removed runner alive)."""
        for runner in self._runners:
            pending = self._pending.get(runner)
            if pending is not None and not pending.done():
                continue  # its last tick still waits on its file's worker
            if runner._halt.is_set():
                continue
            if runner.blocking:
                if self._pool is None:
                    self._pool = ThreadPoolExecutor(FILE_SEAT_THREADS, thread_name_prefix="mm-lab-file-seat")
                self._pending[runner] = self._pool.submit(tick_safely, runner)
                continue
            with self._busy:
                tick_safely(runner)
