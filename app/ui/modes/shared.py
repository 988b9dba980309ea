"""Open and presenter modes: one simulation in the server's scope that every browser watches.

- open (the default on 127.0.0.1): one panel in the server's GUI, shared by every browser;
- presenter (the default on any other address): each browser gets its own panel, locked until the
  teacher types the passcode printed in the terminal; viewers keep their camera, the plots and the
  downloads, and only the unlocked teacher gets a drag handle.
"""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections import OrderedDict
from typing import Any

import viser

from app.ui.modes.base import Stage, close_sessions
from app.ui.modes.open_notice import HELLO_SECONDS, MID_RUN_SECONDS, tell_joiner
from app.ui.page.seat_token import keep_token_html, new_token
from app.ui.panel.lock import PasscodeLock, make_passcode
from app.ui.panel.seat import Seat
from app.ui.session import Rates, Session


class SharedMode(ABC):
    """What open and presenter modes share: the one session, started at once, held while nobody watches.

    A subclass says whether the scene has a drag handle of its own (`own_handle`), what exists before
    any browser (`_furnish`) and what a browser gets when it arrives or leaves (`_seat`, `_unseat`).
    """

    name: str
    rates = Rates()
    own_handle = True

    def __init__(self) -> None:
        self._session: Session | None = None
        self._stage: Stage | None = None

    @property
    def passcode(self) -> str | None:
        return None

    @property
    def session(self) -> Session:
        """The one session every browser watches."""
        assert self._session is not None, "open() first"
        return self._session

    @abstractmethod
    def summary(self) -> str:
        """One line for the terminal: what this mode does."""

    def open(self, stage: Stage) -> None:
        self._stage = stage
        session = Session(
            stage.server,
            stage.scenario,
            stage.robot,
            own_handle=self.own_handle,
            rates=stage.rates,
            replay=stage.replay,
        )
        session.runner.waiting = stage.wait_for_client
        # One shared run: the driver's pull is drawn at once. Not in lab mode, where a round draws
        # every seat and a class of pulls would multiply the rounds.
        session.runner.on_pull = stage.nudge
        self._session = session
        self._furnish(stage, session)
        session.start()

    def sessions(self) -> list[Session]:
        return [] if self._session is None else [self._session]

    def client_connected(self, client: viser.ClientHandle) -> None:
        self._seat(client)
        self.session.runner.waiting = False
        self.session.scene.frame_robot(client)

    def client_disconnected(self, client: viser.ClientHandle) -> None:
        self._unseat(client.client_id)
        session = self.session
        session.forget(client.client_id)
        stage = self._stage
        if stage is not None and stage.wait_for_client and not stage.server.get_clients():
            session.runner.waiting = True

    def close(self, deadline: float) -> None:
        close_sessions(self.sessions(), deadline)

    @abstractmethod
    def _furnish(self, stage: Stage, session: Session) -> None:
        """What the session has before any browser connects."""

    @abstractmethod
    def _seat(self, client: viser.ClientHandle) -> None:
        """Give an arriving browser what it needs beyond the shared views."""

    @abstractmethod
    def _unseat(self, client_id: int) -> None:
        """Take back what `_seat` gave a browser that left."""


#: Seat tokens an open-mode server remembers (the oldest are forgotten first).
KNOWN_TOKENS = 10_000


class OpenMode(SharedMode):
    """Anyone may drive the one simulation: one panel in the server's GUI, shared by every browser.

    Each page is given a seat token (app.ui.page.seat_token); a browser alone on a run going on whose page
    reports a token this server gave (a reload) is not told the run was already going.
    """

    name = "open"

    def __init__(self) -> None:
        super().__init__()
        self._panel: Seat | None = None
        self._known: OrderedDict[str, None] = OrderedDict()  #: tokens this server gave out
        self._lone: dict[int, threading.Timer] = {}  #: client id -> its notice, waiting for its page's token
        self._hello_lock = threading.Lock()

    @property
    def seat(self) -> Seat:
        """The one shared panel."""
        assert self._panel is not None, "open() first"
        return self._panel

    def summary(self) -> str:
        return "open mode: every browser drives the one simulation"

    def _furnish(self, stage: Stage, session: Session) -> None:
        seat = Seat(stage.server.gui, session.commands, stage.lessons)
        seat.on_seat = self._hello
        session.add_seat(seat)
        session.commands.listeners.append(seat.panels.show)
        self._panel = seat
        if stage.lesson is not None:
            seat.lessons.choose(stage.lesson.slug)

    def _seat(self, client: viser.ClientHandle) -> None:
        """Nothing to build (every browser shares the one panel); one joining mid-run is told so (alone:
        once its page said it is no reload, `_hello`)."""
        if self._stage is None:
            return
        others = sum(1 for cid in self._stage.server.get_clients() if cid != client.client_id)
        t = self.session.runner.snapshot.t
        if others > 0 or t < MID_RUN_SECONDS:
            tell_joiner(client, others, t)
            return
        timer = threading.Timer(HELLO_SECONDS, self._tell_lone, (client,))
        timer.daemon = True
        with self._hello_lock:
            self._lone[client.client_id] = timer
        timer.start()

    def _tell_lone(self, client: viser.ClientHandle) -> None:
        with self._hello_lock:
            waiting = self._lone.pop(client.client_id, None) is not None
        if waiting and self._stage is not None and self._stage.connected(client.client_id):
            tell_joiner(client, 0, self.session.runner.snapshot.t)

    def _hello(self, token: str, client: Any) -> None:
        """A page reported its tab's seat token ('' for none): it keeps a token this server knows."""
        if not isinstance(client, viser.ClientHandle):
            return
        with self._hello_lock:
            known = bool(token) and token in self._known
            kept = token if known else new_token()
            self._known[kept] = None
            self._known.move_to_end(kept)
            while len(self._known) > KNOWN_TOKENS:
                self._known.popitem(last=False)
            timer = self._lone.pop(client.client_id, None)
        client.gui.add_html(keep_token_html(kept))
        if timer is not None:
            timer.cancel()
            if not known:  # not a reload of a tab this server knows: told now
                tell_joiner(client, 0, self.session.runner.snapshot.t)

    def _unseat(self, client_id: int) -> None:
        """Nothing to take back but a notice still waiting."""
        with self._hello_lock:
            timer = self._lone.pop(client_id, None)
        if timer is not None:
            timer.cancel()


class PresenterMode(SharedMode):
    """Everyone watches one simulation; each browser's panel is locked until the teacher unlocks it."""

    name = "presenter"
    own_handle = False  #: the unlocked teacher's scene gets one (`Session.give_handle`)

    def __init__(self, passcode: str | None = None) -> None:
        super().__init__()
        self.lock = PasscodeLock(passcode or make_passcode())
        self.seats: dict[int, Seat] = {}  #: client id -> its panel
        self._seats_lock = threading.Lock()

    @property
    def passcode(self) -> str:
        return self.lock.passcode

    def summary(self) -> str:
        return "presenter mode: everyone watches, the teacher unlocks the controls"

    def _furnish(self, stage: Stage, session: Session) -> None:
        if stage.lesson is not None:
            session.commands.load(stage.lesson.scenario, stage.lesson)

    def _seat(self, client: viser.ClientHandle) -> None:
        session, stage = self.session, self._stage
        assert stage is not None
        # One atomic batch: the page gets the panel once its callbacks are wired and the seat is known,
        # so a click as fast as the panel arrives (Unlock with the passcode) is never dropped.
        with client.atomic():
            seat = Seat(
                client.gui,
                session.commands,
                stage.lessons,
                client=client,
                passcode=self.lock,
                on_lock_change=self._lock_changed,
            )
            with self._seats_lock:
                if not stage.connected(client.client_id):
                    return  # left while its panel was being built
                self.seats[client.client_id] = seat
                session.add_seat(seat)

    def _unseat(self, client_id: int) -> None:
        with self._seats_lock:
            seat = self.seats.pop(client_id, None)
        if seat is not None:
            self.session.remove_seat(seat)
        self.lock.forget(client_id)

    def _lock_changed(self, seat: Seat, locked: bool) -> None:
        if seat.client is None:
            return
        if locked:
            self.session.take_handle(seat.client)
        else:
            self.session.give_handle(seat.client)
