"""The lab's other processes: started by the first one, each a whole lab server on its own port.

`spawn_sibling` spawns process k (a fresh interpreter: `multiprocessing`'s spawn start method, so no
thread or lock of the first process is copied) with a `SiblingPlan`: what the first process was
started with, the controller files the command line named (the only ones any process may run), the
supervision limits, and this run's key. The sibling builds its `AppServer` (lab mode, seat numbers
k + 1, k + 1 + N, ...), reports its web port and its desk's address over its pipe, takes the table of
every process's desk, and serves until the first process says stop or goes away (its pipe closes).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import time
import traceback
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any

from app.errors import MMLabError
from app.sim.scenario import Scenario
from app.sim.supervisor import Supervision

#: Seconds the first process waits for a sibling to report (a fresh interpreter imports pinocchio, numba).
START_SECONDS = 120.0


@dataclass(frozen=True)
class SiblingPlan:
    """What lab process `index` of `count` is started with (everything picklable)."""

    index: int
    count: int
    key: bytes = field(repr=False)
    scenario: Scenario
    host: str
    port: int  #: 0: any free port
    passcode: str = field(repr=False)
    max_sims: int | None
    lesson: str | None
    lessons: tuple[str, ...] | None  #: slugs of the lessons offered (None: every lesson in lessons/)
    urdf: str | None
    rates: Any  #: app.ui.session.Rates or None
    trusted: tuple[str, ...]  #: controller files the command line named
    offered: tuple[str, ...]  #: the ones the dropdowns offer
    supervision: Supervision


@dataclass
class Sibling:
    """A started sibling: its process, its pipe, and what it reported."""

    process: Any  #: multiprocessing.Process
    conn: Connection
    port: int
    address: tuple[str, int]

    def stop(self, timeout: float) -> None:
        """Ask it to stop (again); terminate it if it has not after `timeout` seconds."""
        with contextlib.suppress(OSError, ValueError):
            self.conn.send(("stop",))
        self.process.join(timeout)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(1.0)
        self.conn.close()


def spawn_sibling(plan: SiblingPlan) -> tuple[Any, Connection]:
    """Spawn lab process `plan.index` (it reports on the returned pipe: `await_sibling`)."""
    ctx = multiprocessing.get_context("spawn")
    ours, theirs = ctx.Pipe()
    # not a daemon: it starts processes of its own (controller files' supervised workers); it ends
    # when told, or when this process is gone (its pipe closes), and `Hall` stops it at exit
    process = ctx.Process(target=sibling_main, args=(plan, theirs), name=f"mm-lab-lab-{plan.index}")
    process.start()
    theirs.close()
    return process, ours


def await_sibling(index: int, process: Any, ours: Connection, deadline: float) -> Sibling:
    """The sibling once it reported ready; MMLabError if it failed or did not report by `deadline` (monotonic)."""
    if not ours.poll(max(0.0, deadline - time.monotonic())):
        process.terminate()
        raise MMLabError(f"lab process {index} did not start in {START_SECONDS:g} s")
    try:
        report = ours.recv()
    except EOFError:
        report = ("failed", "it exited before reporting")
    if report[0] != "ready":
        process.join(5.0)
        raise MMLabError(f"lab process {index} could not start: {report[1]}")
    return Sibling(process, ours, int(report[1]), tuple(report[2]))


def sibling_main(plan: SiblingPlan, conn: Connection) -> None:
    """Process `plan.index`: serve the lab until told to stop or the first process is gone."""
    # Ctrl-C in the terminal reaches the whole process group: process 0 stops the others in order
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # viser's banner would print this process's own address, which students must not open first
    sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (for the process's life)
    try:
        app = _build(plan)
    except BaseException as exc:
        traceback.print_exc()
        conn.send(("failed", f"{type(exc).__name__}: {exc}"))
        return
    try:
        hall = app.hall
        assert hall is not None
        conn.send(("ready", app.port, hall.address))
        while True:
            try:
                message = conn.recv()
            except (EOFError, OSError):
                return  # the first process is gone
            if message[0] == "peers":
                hall.connect(message[1])
            elif message[0] == "stop":
                return
    finally:
        app.stop()


def _build(plan: SiblingPlan) -> Any:
    from app.lesson import discover_lessons
    from app.model.robot import load_robot
    from app.sim import controller_files, supervisor
    from app.sim.simulation import warm_up
    from app.ui.hall.hall import Hall
    from app.ui.server import AppServer

    supervisor.configure(plan.supervision)
    for path in plan.trusted:
        controller_files.trust(path)
    controller_files.offer(list(plan.offered))
    robot = load_robot(plan.urdf)
    warm_up(robot)
    lessons = None
    if plan.lessons is not None:
        lessons = [lesson for lesson in discover_lessons() if lesson.slug in plan.lessons]
    app = AppServer(
        plan.scenario,
        host=plan.host,
        port=plan.port,
        mode="lab",
        passcode=plan.passcode,
        max_sims=plan.max_sims,
        robot=robot,
        lesson=plan.lesson,
        lessons=lessons,
        rates=plan.rates,
        hall=Hall(plan.index, plan.count, plan.key),
    )
    return app.start()
