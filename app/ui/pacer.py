"""Pacer: one thread stepping many SimThreads in turn (lab mode: a thread per student would not scale)."""

from __future__ import annotations

import threading
import time
import traceback

from app.ui.sim_thread import TICK, SimThread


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

    def __len__(self) -> int:
        return len(self._runners)

    def stop(self, timeout: float = 2.0) -> None:
        """End the thread."""
        self._halt.set()
        if self._thread is not None:
            self._thread.join(timeout)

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
            with self._busy:
                if runner._halt.is_set():
                    continue
                try:
                    runner.tick_once()
                except Exception:  # one runner must not stop the others
                    traceback.print_exc()
