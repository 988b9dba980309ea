"""What a classroom mode is: the `Mode` interface and the `Stage` every mode builds on."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import viser

from app.lesson import Lesson
from app.model.robot import RobotModel
from app.sim.recording_io import SavedRun
from app.sim.scenario import Scenario
from app.ui.session import Rates, Session


@dataclass(frozen=True)
class Stage:
    """The running viser server and what the app was started with."""

    server: viser.ViserServer
    scenario: Scenario  #: the settings every simulation starts with
    robot: RobotModel  #: the robot simulated and drawn
    lessons: Sequence[Lesson]  #: the lessons offered
    lesson: Lesson | None  #: the lesson to open on
    rates: Rates  #: push rates of the render loop
    wait_for_client: bool  #: hold a shared simulation while no browser watches
    replay: SavedRun | None = None  #: a recording every session replays first (`scenario` is its scenario)
    nudge: Callable[[], None] | None = None  #: starts the render loop's next round now (RenderLoop.nudge)

    def connected(self, client_id: int) -> bool:
        """Whether this browser is still connected."""
        return client_id in self.server.get_clients()


class Mode(Protocol):
    """One way of serving a class: who gets which simulation and which panel.

    `AppServer` calls `open` once the server is bound, then the two client hooks from viser's
    threads, `sessions` from the render loop, and `close` once when it stops.
    """

    name: str  #: 'open', 'presenter' or 'lab' (app.ui.panel.lock.MODES)
    rates: Rates  #: the push rates this mode uses unless the server is given others

    @property
    def passcode(self) -> str | None:
        """The teacher's passcode (presenter mode), else None."""
        ...

    def summary(self) -> str:
        """One line for the terminal: what this mode does."""
        ...

    def open(self, stage: Stage) -> None:
        """Build what exists before any browser connects and start its simulations."""
        ...

    def client_connected(self, client: viser.ClientHandle) -> None:
        """A browser arrived (viser's thread; may block while its panel is built)."""
        ...

    def client_disconnected(self, client: viser.ClientHandle) -> None:
        """A browser left."""
        ...

    def sessions(self) -> list[Session]:
        """Every live session, for the render loop."""
        ...

    def close(self, deadline: float) -> None:
        """Stop every simulation by time.monotonic() `deadline` (signal all first, then wait)."""
        ...


def close_sessions(sessions: Sequence[Session], deadline: float) -> None:
    """Stop these sessions: signal every simulation thread first, then wait for each until `deadline`."""
    for session in sessions:
        session.closed = True
        session.runner.stop(0.0)
    for session in sessions:
        session.close(max(0.1, deadline - time.monotonic()))
