"""Where a sweep's runs execute: this process, local worker processes, or a Dask distributed cluster.

Each engine is a context manager with `imap(fn, items)`, which yields (item, result or the exception
it raised) as runs finish, and `stop()`, which drops what has not run (Ctrl-C, the app's Stop).
"""

from __future__ import annotations

import itertools
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from app.errors import ConfigError
from app.sim.sweep import warm_up

#: Seconds to wait for a Dask scheduler to answer before giving up (bad input must fail in seconds).
DASK_CONNECT_TIMEOUT = 3.0
#: Seconds to wait for a scheduler's first worker (workers may still be starting).
DASK_WORKER_TIMEOUT = 20.0


def available_cores() -> int:
    """The cores this process may run on (the default --workers)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class SerialEngine:
    """Every run in this process, one after the other (no start-up cost; the live app's choice)."""

    name = "this process"

    def __enter__(self) -> SerialEngine:
        warm_up()  # the kernels are loaded before the first run, so its wall_s is the run's alone
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def imap(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        """Run the items in order."""
        for item in items:
            try:
                yield item, fn(item)
            except Exception as exc:
                yield item, exc

    def stop(self) -> None:
        """Nothing runs in the background."""


#: Runs handed to the local workers ahead of those running, per worker: enough to keep each busy,
#: few enough that a plan of 100 000 runs is never in memory at once (tasks are made as they go).
AHEAD_PER_WORKER = 4
#: Seconds the workers wait for each other at start-up (a first run after install compiles for ~30 s).
MEET_TIMEOUT = 120.0
_peers: Any = None  # this worker's start-up barrier (set by its initializer)


def _init_local_worker(peers: Any, prepare: Callable[[], None] | None = None) -> None:
    global _peers
    # Ctrl-C reaches the whole process group: only the parent handles it (it stops the pool).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    warm_up()
    if prepare is not None:
        prepare()
    _peers = peers


def _meet() -> None:
    """Block until every worker process is up and warm (so the first runs spread over all of them)."""
    _peers.wait(timeout=MEET_TIMEOUT)


class LocalEngine:
    """Runs on `workers` local processes, each loading the compiled kernels once (its initializer).

    `prepare` (a module-level function) runs in each worker after that, before the first run
    (grading: start the supervised workers' forkserver).
    """

    def __init__(self, workers: int | None = None, prepare: Callable[[], None] | None = None) -> None:
        self.workers = workers or available_cores()
        self._prepare = prepare
        if self.workers < 1:
            raise ConfigError(f"--workers must be >= 1, got {self.workers}")
        self.name = f"{self.workers} local processes"
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> LocalEngine:
        # spawn, not fork: the live app calls this from a process with threads running.
        ctx = multiprocessing.get_context("spawn")
        peers = ctx.Barrier(self.workers)
        self._pool = ProcessPoolExecutor(
            self.workers, mp_context=ctx, initializer=_init_local_worker, initargs=(peers, self._prepare)
        )
        try:  # one meeting per worker: each submit finds no idle process, so all of them start now
            wait([self._pool.submit(_meet) for _ in range(self.workers)])
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def imap(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        """Submit the items a few per worker ahead; yield each as it finishes."""
        assert self._pool is not None, "use the engine in a with block"
        source = iter(items)
        pending: dict[Future[Any], Any] = {}
        while True:
            pool = self._pool
            if pool is None:  # stopped
                return
            taken = 0
            for item in itertools.islice(source, AHEAD_PER_WORKER * self.workers - len(pending)):
                taken += 1
                try:
                    pending[pool.submit(fn, item)] = item
                except Exception as broken:  # a worker died (BrokenProcessPool): this run is an error row too
                    yield item, broken
            if not pending and not taken:
                return
            if not pending:
                continue
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                item = pending.pop(future)
                exc = future.exception()
                yield item, future.result() if exc is None else exc

    def stop(self) -> None:
        """Cancel what has not started and end the workers now (a run in progress is dropped)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())  # no public way before Python 3.14
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            proc.terminate()
        for proc in procs:
            proc.join(timeout=5)


class DaskEngine:
    """Submits the runs to a running Dask distributed scheduler (`dask scheduler`, `dask worker …`)."""

    def __init__(
        self, address: str, timeout: float = DASK_CONNECT_TIMEOUT, prepare: Callable[[], None] | None = None
    ) -> None:
        self.address = address
        self._prepare = prepare  #: run on every worker after warm_up (as LocalEngine's)
        self.name = f"dask {address}"
        self._timeout = timeout
        self._client: Any = None
        self._futures: list[Any] = []

    def __enter__(self) -> DaskEngine:
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError("--dask needs dask's distributed: pip install 'mm-lab[cluster]'") from None
        try:
            self._client = Client(self.address, timeout=self._timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise ConfigError(f"--dask: cannot reach a Dask scheduler at {self.address}: {exc}") from None
        try:
            self._client.wait_for_workers(1, timeout=DASK_WORKER_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            self._client.close()
            raise ConfigError(f"--dask: the scheduler at {self.address} has no workers ({exc})") from None
        try:  # each worker loads the kernels now, so no run's wall_s includes it; and mm-lab is there
            self._client.run(warm_up)
            if self._prepare is not None:
                self._client.run(self._prepare)
        except Exception as exc:
            self._client.close()
            raise ConfigError(
                f"--dask: the workers at {self.address} cannot run mm-lab (install it on every machine, "
                f"the scheduler's too): {type(exc).__name__}: {exc}"
            ) from None
        return self

    def __exit__(self, *exc: object) -> None:
        if self._client is not None:
            self._client.close(timeout=self._timeout)
            self._client = None

    def imap(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        """Submit every item (not cached by key: each run is wanted); yield each as it finishes."""
        from distributed import as_completed as dask_completed

        items = list(items)  # the scheduler takes the whole plan at once
        futures = self._client.map(fn, items, pure=False)
        self._futures = futures
        of = {f.key: item for f, item in zip(futures, items, strict=True)}
        for future in dask_completed(futures, loop=self._client.loop):
            if future.status == "finished":
                yield of[future.key], future.result()
            else:
                yield of[future.key], future.exception()

    def stop(self) -> None:
        """Cancel the runs not finished."""
        if self._client is not None and self._futures:
            self._client.cancel(self._futures)
