"""The worker process that runs a controller file (the other side of `app.sim.supervisor`).

It loads the file, keeps the `StudentLoop` of the run and answers the server's messages, one at a
time, over a pipe from the server (never from a browser): ("probe", path), ("load", path, law,
plant, limits), ("configure", law, plant, limits), ("returns", value), ("initial_state", q0,
scenario), ("adopt", plant_state, scenario), ("steps", ...), ("steps_in_parts", part, ...),
("outputs", ...). Each answer is ("ok", (value, returns)), ("controller_error", message, kind),
("file_error", message) or ("internal", traceback); "steps_in_parts" sends ("part", (Steps,
returns)) after each part of its steps before its answer.
"""

from __future__ import annotations

import contextlib
import faulthandler
import multiprocessing
import os
import resource
import select
import signal
import sys
import tempfile
import threading
import traceback
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from app.control import student
from app.control.observation import ControllerModel
from app.control.student import ControllerError, ControllerFileError, LoadedController, load
from app.sim import closed_loop as cl
from app.sim.student_loop import StudentLoop


def _limit_address_space(memory_mb: float) -> None:
    """Cap the address space at what the worker has now plus its memory limit (irreversibly: hard = soft)."""
    try:
        with open("/proc/self/statm") as f:
            size = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        cap = size + int(memory_mb * 2**20)
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    except (OSError, ValueError):
        pass  # the supervisor's RSS watch still bounds it


class _Runs:
    """The file loaded in this worker and the loop of its current run."""

    def __init__(self, send: Callable[[tuple[Any, ...]], None]) -> None:
        self.controller: LoadedController | None = None
        self.loop: StudentLoop | None = None
        self.send = send  #: sends one part of an answer given in parts

    def load(self, path: str) -> LoadedController:
        previous = self.controller
        self.controller = None
        self.loop = None
        if previous is not None:
            sys.modules.pop(previous.control.__module__, None)  # its functions keep their globals
        controller = load(path)
        self.controller = controller
        return controller

    def make_loop(self, law: Any, plant: Any, limits: Any) -> StudentLoop:
        assert self.controller is not None, "no file loaded"
        model = ControllerModel.make(law.geo, law.Pi, law.psi_nominal, law.gains)
        old = self.loop
        self.loop = StudentLoop(self.controller, model, law, plant, limits)
        if old is not None:
            self.loop.returns = old.returns  # what it returns, probed at its first call, still holds
        return self.loop

    def handle(self, message: tuple[Any, ...]) -> Any:
        op, args = message[0], message[1:]
        if op == "probe":
            return load(args[0]).info()
        if op == "load":
            info = self.load(args[0]).info()
            self.make_loop(*args[1:])
            return info
        if op == "configure":
            self.make_loop(*args)
            return None
        loop = self.loop
        if loop is None:
            raise RuntimeError(f"{op!r} before a file was loaded")
        if op == "returns":
            loop.returns = args[0]
            return None
        if op in ("initial_state", "adopt", "steps", "outputs"):
            return getattr(loop, op)(*args)
        if op == "steps_in_parts":
            self.steps_in_parts(loop, *args)
            return None
        raise RuntimeError(f"unknown request {op!r}")

    def steps_in_parts(self, loop: StudentLoop, part: int, w0: np.ndarray, *plan: np.ndarray | None) -> None:
        """`steps` over the plan (starts, hs, refs, forces, sensors, log_after, complete) in parts of
        `part` sub-steps, each part's Steps sent as it ends: the server keeps the rows of every part
        it got if the worker has to be stopped later, and waits once, not once a part. Ends after a
        part that stopped."""
        w, n = w0, len(plan[1])  # type: ignore[arg-type]
        for a in range(0, n, part):
            piece: tuple[Any, ...] = tuple(None if x is None else x[a : a + part] for x in plan)
            out = loop.steps(w, *piece)
            self.send(("part", (out, loop.returns)))
            if out.status != cl.STATUS_OK or out.done < min(part, n - a):
                return
            w = out.w


def _answer(runs: _Runs, message: tuple[Any, ...]) -> tuple[Any, ...]:
    try:
        value = runs.handle(message)
        return ("ok", (value, None if runs.loop is None else runs.loop.returns))
    except ControllerError as exc:
        return ("controller_error", str(exc), exc.kind)
    except ControllerFileError as exc:
        return ("file_error", str(exc))
    except BaseException:  # a bug of ours: say it, keep serving
        return ("internal", traceback.format_exc())


def _orphan_watch() -> None:
    """End the worker when the server that started it is gone, even while the file loops.

    (Its parent process is the forkserver, which every worker keeps alive; multiprocessing's parent
    sentinel is a pipe the server itself holds open.)
    """
    parent = multiprocessing.parent_process()
    if parent is None:
        return
    with contextlib.suppress(OSError, ValueError):
        select.select([parent.sentinel], [], [])
    os._exit(0)


def main(conn: Connection, clock: Any, memory_mb: float) -> None:
    """Serve the server's requests until it closes the pipe."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the server's to handle (it stops the worker)
    # A file stuck in a loop never reads the pipe's end: this thread still sees a server that died.
    threading.Thread(target=_orphan_watch, daemon=True, name="mm-lab-orphan-watch").start()
    fd, dump_path = tempfile.mkstemp(prefix="mm-lab-stack-", suffix=".txt")
    dump = os.fdopen(fd, "w")
    faulthandler.register(signal.SIGUSR1, file=dump, all_threads=True)
    with open("/proc/self/statm") as f:
        base_rss = int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    _limit_address_space(memory_mb)
    student.set_call_clock(clock, memory_mb)
    conn.send(("ready", dump_path, base_rss))
    runs = _Runs(conn.send)
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            break
        reply = _answer(runs, message)
        try:
            conn.send(reply)
        except (OSError, ValueError):
            break
        except Exception:  # an answer that does not pickle: say so instead
            conn.send(("internal", traceback.format_exc()))
    with contextlib.suppress(OSError):
        Path(dump_path).unlink()
