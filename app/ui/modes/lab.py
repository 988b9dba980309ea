"""Lab mode (`--lab`): every browser gets its own simulation, scene and panel (viser's per-client API).

A browser's session is built when it connects and closed when it leaves, at most `max_sims` at
once; the next browsers wait in a `WaitingLine`. Every simulation is stepped by one `Pacer` thread
(one thread per student made the threads fight over the GIL: benchmarks/bench_lab.py).
"""

from __future__ import annotations

import threading
import time
import traceback

import viser

from app.errors import ConfigError
from app.ui.modes.base import Stage, close_sessions
from app.ui.modes.waiting_line import WaitingLine
from app.ui.pacer import Pacer
from app.ui.seat import LAB_BANNER, Seat
from app.ui.session import LAB_RATES, LAB_TICK, Session
from app.ui.sweep_desk import LAB_REASON

#: Simulations at once unless --max-sims says otherwise (measured: benchmarks/bench_lab.py).
DEFAULT_MAX_SIMS = 20


class LabMode:
    """One session per browser, in that browser's scope, at most `max_sims` at once."""

    name = "lab"
    rates = LAB_RATES

    def __init__(self, max_sims: int | None = None) -> None:
        if max_sims is not None and max_sims < 1:
            raise ConfigError(f"max_sims must be >= 1, got {max_sims}")
        self.max_sims = max_sims or DEFAULT_MAX_SIMS
        self.by_client: dict[int, Session] = {}  #: client id -> its session
        self.line = WaitingLine(self.max_sims)
        self.pacer = Pacer(LAB_TICK)  #: steps every simulation
        self._building: set[int] = set()  #: client ids whose session is being built (they count toward max_sims)
        self._lock = threading.Lock()
        self._closing = threading.Event()
        self._stage: Stage | None = None

    @property
    def passcode(self) -> str | None:
        return None

    @property
    def building(self) -> int:
        """Sessions being built right now."""
        return len(self._building)

    def summary(self) -> str:
        return f"lab mode: one simulation per browser, at most {self.max_sims}"

    def open(self, stage: Stage) -> None:
        self._stage = stage
        stage.server.scene.world_axes.visible = False
        stage.server.gui.main_panel.dock_right()

    def sessions(self) -> list[Session]:
        with self._lock:
            return list(self.by_client.values())

    def client_connected(self, client: viser.ClientHandle) -> None:
        self._admit(client)

    def client_disconnected(self, client: viser.ClientHandle) -> None:
        cid = client.client_id
        with self._lock:
            session = self.by_client.pop(cid, None)
        self.line.leave(cid)
        if session is not None:
            session.close()
            self._admit_next()

    def close(self, deadline: float) -> None:
        self._closing.set()
        with self._lock:
            sessions = list(self.by_client.values())
            self.by_client.clear()
        close_sessions(sessions, deadline)
        self.pacer.stop(max(0.1, deadline - time.monotonic()))

    # -- admitting browsers ----------------------------------------------------------------------
    def _admit(self, client: viser.ClientHandle, *, again: bool = False) -> None:
        """Give a browser its own session, or a place in line when max_sims are running (`again`: at its head)."""
        cid = client.client_id
        with self._lock:
            full = len(self.by_client) + len(self._building) >= self.max_sims
            if not full:
                self._building.add(cid)
        if full:
            self.line.join(client, first=again)
            return
        session: Session | None = None
        try:
            session = self._build(client)
        except Exception as exc:  # one broken session must not take the server down
            traceback.print_exc()
            client.gui.add_markdown(
                f"**mm-lab could not start your simulation** ({type(exc).__name__}); reload the page."
            )
        stage = self._stage
        with self._lock:
            self._building.discard(cid)
            keep = session is not None and stage is not None and stage.connected(cid) and not self._closing.is_set()
            if keep and session is not None:
                self.by_client[cid] = session
        if keep and session is not None:
            session.start()
            return
        if session is not None:
            session.close()  # the browser left while its session was built
        self._admit_next()

    def _build(self, client: viser.ClientHandle) -> Session:
        stage = self._stage
        assert stage is not None, "open() first"
        session = Session(client, stage.scenario, stage.robot, rates=stage.rates, pacer=self.pacer, replay=stage.replay)
        session.commands.sweeps.disabled = LAB_REASON  # README 'Sweeps': no sweeps in lab mode
        seat = Seat(client.gui, session.commands, stage.lessons, client=client, banner=LAB_BANNER)
        session.add_seat(seat)
        session.commands.listeners.append(seat.panels.show)
        if stage.lesson is not None:
            seat.lessons.choose(stage.lesson.slug)
        session.scene.frame_robot(client)
        return session

    def _admit_next(self) -> None:
        """A seat freed up: the first browser in line gets it."""
        with self._lock:
            if len(self.by_client) + len(self._building) >= self.max_sims:
                return
        client = self.line.pop()
        if client is not None and self._stage is not None and self._stage.connected(client.client_id):
            self._admit(client, again=True)
