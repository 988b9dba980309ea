"""Student code runs supervised: a controller file's run in a worker process of its own.

Whatever the file does (loops, sleeps, raises any BaseException, calls `os._exit`, allocates
without bound, prints), only its own run stops: the server, every other simulation and every
other browser go on. The worker (`app.sim.controller_worker`) loads the file and runs the Python
RK4 loop (`app.sim.student_loop.StudentLoop`); the server sends it one chunk of steps at a time
(a run without a budget: its whole plan in one request, answered chunk by chunk) and, while it
waits (the GIL released), watches three things:
- the call of the file in progress (the worker stamps its start on a shared clock): longer than
  `Supervision.call_seconds` (loading: `load_seconds`) and the worker is killed, after a stack dump
  that names the line it was stuck on;
- the worker's resident memory above what it started with: more than `memory_mb` and it is killed
  (the worker also caps its address space there, so most runaway allocations fail at once with a
  MemoryError the file's line is named for);
- that it is alive (`os._exit`, a segfault).
A whole job (a grade) may also have a `deadline`. A worker that had to be stopped is gone; the next
request (a Reset, a save of the file) starts a fresh one.

Workers are forked from a forkserver that imported and warmed the kernels once
(`app.sim.worker_preload`), so a worker starts in tens of milliseconds, not the seconds of a new
interpreter, and a server's threads are never forked.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import re
import signal
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from app.control.student import CALL_LOAD, CALL_NAMES, ControllerError, ControllerFileError
from app.errors import ConfigError

#: How often the waiting server looks at the worker [s] (a stall shows within this of its limit).
POLL_SECONDS = 0.05
#: The worker's resident memory is read at most this often [s] (one small /proc read).
RSS_PERIOD = 0.2
#: A worker that says nothing this long after it was started is taken for dead [s] (the first one
#: waits for the forkserver to import and warm the kernels: ~1-3 s, or a compile after install).
START_SECONDS = 180.0
#: How long the stack dump of a stuck worker is waited for before it is killed [s].
DUMP_SECONDS = 0.5


@dataclass(frozen=True)
class Supervision:
    """The limits a controller file runs under (`--call-limit`, `--memory-limit`; docs/controller.md)."""

    call_seconds: float = 2.0  #: one call of control(obs) or initial_state(scenario)
    load_seconds: float = 10.0  #: executing the file's top level
    memory_mb: float = 1024.0  #: the worker's memory above what it starts with
    deadline: float | None = None  #: time.monotonic() by which the whole job must be done (a grade)
    deadline_text: str = ""  #: what the deadline is, for the message ("the grade's 300 s")

    def __post_init__(self) -> None:
        for name in ("call_seconds", "load_seconds", "memory_mb"):
            value = getattr(self, name)
            if not value > 0 or value != value or value == float("inf"):
                raise ConfigError(f"{name} must be a positive number, got {value}")

    def until(self, seconds: float, text: str) -> Supervision:
        """The same limits with the whole job bounded to `seconds` from now."""
        return replace(self, deadline=time.monotonic() + seconds, deadline_text=text)


_default = Supervision()


def configure(supervision: Supervision) -> None:
    """The limits every worker started from now on runs under (the CLI's flags)."""
    global _default
    _default = supervision


def current() -> Supervision:
    """The limits in force."""
    return _default


class WorkerStoppedError(ControllerError):
    """The worker running a controller file had to be stopped (stuck, out of memory, dead, out of time)."""


_context: Any = None


def context() -> Any:
    """The forkserver context whose server has imported and warmed the kernels."""
    global _context
    if _context is None:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["app.sim.worker_preload"])
        _context = ctx
    return _context


def prestart() -> None:
    """Start the forkserver now, so that the first controller file does not wait for it."""
    from multiprocessing import forkserver

    context()
    forkserver.ensure_running()


def start_warm() -> None:
    """Start the forkserver and wait until it has warmed the kernels (one worker started and ended)."""
    worker = Worker()
    try:
        worker._start()
    finally:
        worker.kill()


def rss_bytes(pid: int) -> int:
    """Resident memory of a process [bytes] (0 if it is gone)."""
    try:
        with open(f"/proc/{pid}/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, IndexError, ValueError):
        return 0


_FRAME = re.compile(r'File "(?P<file>.*)", line (?P<line>\d+)')


def stuck_line(dump: str, path: Path) -> int | None:
    """The line of `path` a faulthandler dump (most recent call first) shows the worker in."""
    for match in _FRAME.finditer(dump):
        if match["file"] == str(path):
            return int(match["line"])
    return None


def _exit_text(code: int | None) -> str:
    if code is None:
        return "stopped answering"
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"ended with exit code {code} (os._exit or a crash)"


def _stop(proc: Any, conn: Connection | None, dump_path: str | None) -> None:
    """Kill a worker and clean up after it (also the finalizer of a Worker nobody holds any more)."""
    if conn is not None:
        conn.close()
    if proc is not None and proc.is_alive():
        proc.kill()
        proc.join(2.0)
    if dump_path:
        with contextlib.suppress(OSError):
            os.unlink(dump_path)


class Worker:
    """One supervised worker process; `request` sends it a message and waits for the answer within the limits.

    Not thread-safe: one simulation (one thread at a time) owns a worker.
    """

    def __init__(self, supervision: Supervision | None = None) -> None:
        self.supervision = supervision or current()
        self.path: Path | None = None  #: the controller file it runs (for messages)
        self._proc: Any = None
        self._conn: Connection | None = None
        self._clock: Any = None
        self._dump_path: str | None = None
        self._base_rss = 0
        self._rss_due = 0.0
        self._finalizer: Any = None
        self.started = 0  #: workers started so far (tests: a failure means a fresh one)

    @property
    def alive(self) -> bool:
        """Whether the worker process runs."""
        return self._proc is not None and self._proc.is_alive()

    @property
    def pid(self) -> int | None:
        """The worker's process id (None: none running)."""
        return None if self._proc is None else self._proc.pid

    def busy_for(self) -> tuple[float, str] | None:
        """How long the call of the file in progress has run [s] and what it is, or None."""
        clock = self._clock
        if clock is None or not self.alive:
            return None
        started = clock[0]
        if not started:
            return None
        return max(0.0, time.monotonic() - started), CALL_NAMES.get(clock[1], "the file's code")

    def _start(self) -> None:
        from app.sim.controller_worker import main

        ctx = context()
        parent, child = ctx.Pipe()
        clock = ctx.RawArray("d", 2)
        proc = ctx.Process(
            target=main, args=(child, clock, self.supervision.memory_mb), daemon=True, name="mm-lab-controller"
        )
        proc.start()
        child.close()
        self._proc, self._conn, self._clock = proc, parent, clock
        self.started += 1
        if not parent.poll(START_SECONDS):
            self.kill()
            raise WorkerStoppedError("the controller's worker process did not start (is the machine out of memory?)")
        try:
            _, self._dump_path, self._base_rss = parent.recv()
        except (EOFError, OSError):
            code = proc.exitcode if proc.join(1.0) is None else None
            self.kill()
            raise WorkerStoppedError(f"the controller's worker process {_exit_text(code)} as it started") from None
        self._finalizer = weakref.finalize(self, _stop, proc, parent, self._dump_path)

    def kill(self) -> None:
        """Stop the worker now (a new one starts at the next request)."""
        if self._finalizer is not None:
            self._finalizer()
        else:
            _stop(self._proc, self._conn, self._dump_path)
        self._proc = self._conn = self._clock = self._dump_path = self._finalizer = None

    def close(self) -> None:
        """End the worker (the same as kill: it holds nothing worth a goodbye)."""
        self.kill()

    def request(self, message: tuple[Any, ...], on_part: Callable[[Any], None] | None = None) -> Any:
        """Send `message`, wait for the answer within the limits; its value, or the error it raised.

        A request answered in parts (`on_part`: each part's value, as it arrives) is watched the same
        way all along. Raises ControllerError (the file raised or returned something wrong: the
        worker goes on), ControllerFileError (the file does not load), or WorkerStoppedError (the
        worker was stopped).
        """
        if not self.alive:
            if self._proc is not None:
                self.kill()
            if message[0] not in ("probe", "load"):  # a run's worker that is gone takes its run with it
                raise WorkerStoppedError(f"{self._where()}: the controller's process is gone", "exit")
            self._start()
        assert self._conn is not None
        self._check_deadline()
        self._check_memory(time.monotonic())
        try:
            self._conn.send(message)
        except (OSError, ValueError):
            raise self._died() from None
        reply = self._wait(on_part)
        kind = reply[0]
        if kind == "ok":
            return reply[1]
        if kind == "controller_error":
            raise ControllerError(reply[1], reply[2])
        if kind == "file_error":
            raise ControllerFileError(reply[1])
        raise RuntimeError(f"internal error in the controller's worker:\n{reply[1]}")

    def _wait(self, on_part: Callable[[Any], None] | None = None) -> tuple[Any, ...]:
        conn, clock = self._conn, self._clock
        assert conn is not None and clock is not None
        while True:
            if conn.poll(POLL_SECONDS):
                try:
                    reply: tuple[Any, ...] = conn.recv()
                except (EOFError, OSError):
                    raise self._died() from None
                if reply[0] != "part" or on_part is None:
                    return reply
                on_part(reply[1])  # then the same watch as after a quiet poll: parts may come for long
            now = time.monotonic()
            started, what = clock[0], clock[1]
            limit = self.supervision.load_seconds if what == CALL_LOAD else self.supervision.call_seconds
            if started and now - started > limit:
                raise self._stuck(what, limit)
            self._check_memory(now)
            if not self._proc.is_alive():
                raise self._died()
            self._check_deadline()

    def _where(self, line: int | None = None) -> str:
        path = "the controller file" if self.path is None else str(self.path)
        return path if line is None else f"{path}:{line}"

    def _stuck(self, what: float, limit: float) -> WorkerStoppedError:
        """Dump the stuck worker's stack (the line it is on), kill it, say so."""
        line = None
        if self._dump_path and self.path is not None:
            try:
                os.kill(self._proc.pid, signal.SIGUSR1)
                end = time.monotonic() + DUMP_SECONDS
                while time.monotonic() < end:
                    time.sleep(0.02)
                    with open(self._dump_path) as f:
                        line = stuck_line(f.read(), self.path)
                    if line is not None:
                        break
            except OSError:
                pass
        self.kill()
        call = CALL_NAMES.get(what, "the file's code")
        verb, per = ("did not finish", "for loading") if what == CALL_LOAD else ("did not return", "per call")
        return WorkerStoppedError(f"{self._where(line)}: {call} {verb} within {limit:g} s (the limit {per})", "timeout")

    def _check_memory(self, now: float) -> None:
        if now < self._rss_due or self._proc is None:
            return
        self._rss_due = now + RSS_PERIOD
        used = rss_bytes(self._proc.pid) - self._base_rss
        if used > self.supervision.memory_mb * 2**20:
            what = self._clock[1] if self._clock is not None and self._clock[0] else 0.0
            self.kill()
            call = CALL_NAMES.get(what, "the file's code")
            limit = self.supervision.memory_mb
            text = f"{self._where()}: {call} used more than {limit:g} MB of memory (the limit)"
            raise WorkerStoppedError(text, "memory")

    def _check_deadline(self) -> None:
        deadline = self.supervision.deadline
        if deadline is not None and time.monotonic() > deadline:
            self.kill()
            raise WorkerStoppedError(
                f"{self._where()}: {self.supervision.deadline_text or 'the time limit'} ran out", "deadline"
            )

    def _died(self) -> WorkerStoppedError:
        proc = self._proc
        what = self._clock[1] if self._clock is not None and self._clock[0] else 0.0
        if proc is not None:
            proc.join(1.0)
        code = None if proc is None else proc.exitcode
        self.kill()
        during = f" during {CALL_NAMES[what]}" if what in CALL_NAMES else ""
        return WorkerStoppedError(f"{self._where()}: the controller's process {_exit_text(code)}{during}", "exit")
