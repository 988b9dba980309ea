"""Lab mode (`--lab`): every browser gets its own simulation, scene and panel (viser's per-client API).

A browser's session is built when it connects and closed when it leaves, at most `max_sims` at
once; the next browsers wait in a `WaitingLine`. Every simulation is stepped by one `Pacer` thread
(one thread per student made the threads fight over the GIL: benchmarks/bench_lab.py). Every seat
is in the `ClassRoll` with its student's display name; the browser that types the passcode gets
the Class tab (app.ui.modes.class_view) and keeps its own seat.

A browser that leaves is held for `app.ui.page.seat_token.HOLD_SECONDS` (its simulation waiting, not
counted against `max_sims`): a page of the same tab that comes back in that time (a reload)
reports the seat token the server gave it and gets its run back, with its seat number and name in
the class view. A teacher's reloaded page gets its seat back, but types the passcode again.
"""

from __future__ import annotations

import threading
import time
import traceback
from typing import TYPE_CHECKING

import viser

from app.errors import ConfigError
from app.ui.modes.base import Stage, close_sessions
from app.ui.modes.class_roll import NAME_MAX, ClassRoll, clean_name
from app.ui.modes.class_view import ClassView
from app.ui.modes.class_watch import ClassWatch
from app.ui.modes.waiting_line import WaitingLine
from app.ui.page.seat_token import HOLD_SECONDS, Held, SeatHolds, keep_token_html, new_token
from app.ui.panel.links import link_name, page_address
from app.ui.panel.lock import PASSCODE_MAX, PasscodeLock, make_passcode
from app.ui.panel.panels import set_value
from app.ui.panel.seat import LAB_BANNER, Seat
from app.ui.run.pacer import Pacer
from app.ui.run.sweep_desk import LAB_REASON
from app.ui.session import LAB_RATES, LAB_TICK, Session

if TYPE_CHECKING:  # app.ui.hall builds on this module
    from app.ui.hall.hall import Hall

#: Simulations at once unless --max-sims says otherwise (measured: benchmarks/bench_lab.py).
DEFAULT_MAX_SIMS = 30
#: What every student is told once, when their seat starts.
TOLD_TEACHER = (
    "Your teacher can see your run: the class view shows your name (the 'your name' box at the top, "
    "else Seat N), lesson, settings and how your simulation is doing. No other student sees them."
)
TEACHER_FOLDER = "Teacher: open the class view"
NAME_LABEL = "your name"
#: What a student whose page reloaded is told (numbers only).
WELCOME_BACK = "welcome back: your run continues from t = {t:.1f} s with its settings and history"
#: What a page is told that comes back to a run this server no longer holds.
RUN_GONE = (
    "your earlier run is no longer on the server (the server was restarted, or the tab was away longer "
    "than the {minutes:.0f} minutes a seat is kept): this is a new run"
)


class TeacherBox:
    """A lab seat's 'Teacher' folder: the passcode field and Unlock (the class view opens on success)."""

    def __init__(self, gui: viser.GuiApi, order: float | None) -> None:
        self.folder = gui.add_folder(TEACHER_FOLDER, expand_by_default=False, order=order)
        with self.folder:
            self.passcode = gui.add_text("passcode", "", hint="Printed in the terminal that runs mm-lab serve")
            self.unlock = gui.add_button("Unlock", icon=viser.Icon.LOCK_OPEN)


class LabMode:
    """One session per browser, in that browser's scope, at most `max_sims` at once."""

    name = "lab"
    rates = LAB_RATES

    def __init__(self, max_sims: int | None = None, passcode: str | None = None) -> None:
        if max_sims is not None and max_sims < 1:
            raise ConfigError(f"max_sims must be >= 1, got {max_sims}")
        self.max_sims = max_sims or DEFAULT_MAX_SIMS
        self.lock = PasscodeLock(passcode or make_passcode())  #: the teacher's passcode (presenter mode's rules)
        self.roll = ClassRoll()  #: every seat of this server's life
        self.watch = ClassWatch(self.roll)  #: samples the seats, refreshes the teachers' Class tabs
        self.teachers: dict[int, ClassView] = {}  #: client id -> its Class tab
        self.by_client: dict[int, Session] = {}  #: client id -> its session
        self.line = WaitingLine(self.max_sims)
        self.pacer = Pacer(LAB_TICK)  #: steps every simulation
        self._building: set[int] = set()  #: client ids whose session is being built (they count toward max_sims)
        self._lock = threading.Lock()
        self._closing = threading.Event()
        self._stage: Stage | None = None
        self._names: dict[int, str] = {}  #: client id -> the name its link gave before its seat joined the roll
        #: Seats whose browser left, by token, until it comes back or HOLD_SECONDS pass (app.ui.page.seat_token).
        self.holds = SeatHolds(HOLD_SECONDS, self._free)
        self._tokens: dict[int, str] = {}  #: client id -> the seat token its page was given
        self._early: dict[int, str] = {}  #: client id -> the token its page reported before its seat was admitted
        self._name_fields: dict[int, viser.GuiTextHandle] = {}  #: client id -> its 'your name' box
        self.hall: Hall | None = None  #: this process's place in a lab on several processes, or None: alone

    def join_hall(self, hall: Hall) -> None:
        """Serve as one of `hall.count` processes: seat numbers k + 1, k + 1 + N, ...; the class view sees them all."""
        self.hall = hall
        self.roll.first, self.roll.stride = hall.first_seat, hall.count

    @property
    def passcode(self) -> str:
        return self.lock.passcode

    @property
    def building(self) -> int:
        """Sessions being built right now."""
        return len(self._building)

    def summary(self) -> str:
        return f"lab mode: one simulation per browser, at most {self.max_sims}; the passcode opens the class view"

    def open(self, stage: Stage) -> None:
        self._stage = stage
        stage.server.scene.world_axes.visible = False
        stage.server.gui.main_panel.dock_right()
        self.watch.start()

    def sessions(self) -> list[Session]:
        with self._lock:
            return list(self.by_client.values())

    def client_connected(self, client: viser.ClientHandle) -> None:
        self._admit(client)

    def client_disconnected(self, client: viser.ClientHandle) -> None:
        cid = client.client_id
        with self._lock:
            session = self.by_client.pop(cid, None)
            view = self.teachers.pop(cid, None)
            token = self._tokens.pop(cid, None)
            self._early.pop(cid, None)
            self._name_fields.pop(cid, None)
        if view is not None:
            self.watch.remove(view)
        record = self.roll.get(cid)
        self.roll.leave(cid)
        self.lock.forget(cid)
        self.line.leave(cid)
        if session is None:
            return
        if token is not None and record is not None and self.holds.seconds > 0 and not self._closing.is_set():
            session.detach()  # its run waits for the tab to come back (a reload)
            self.holds.hold(token, Held(session, record))
        else:
            session.close()
        self._admit_next()

    def close(self, deadline: float) -> None:
        self._closing.set()
        self.watch.stop(max(0.1, deadline - time.monotonic()))
        with self._lock:
            sessions = list(self.by_client.values())
            self.by_client.clear()
        close_sessions(sessions + [held.session for held in self.holds.release_all()], deadline)
        self.pacer.stop(max(0.1, deadline - time.monotonic()))

    def _free(self, held: Held) -> None:
        """A held seat's browser did not come back in time: its simulation ends."""
        held.session.close(1.0)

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
            self.roll.join(cid, session, session.seats[0] if session.seats else None, self._names.pop(cid, ""))
            session.start()
            client.add_notification("The teacher sees your run", TOLD_TEACHER, with_close_button=True, color="blue")
            with self._lock:
                early = self._early.pop(cid, None)
            if early is not None:
                self._give_token(client, early)
            return
        with self._lock:
            self._name_fields.pop(cid, None)
            self._early.pop(cid, None)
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
        order = seat.banner.order if seat.banner is not None else None
        hint = f"Shown to your teacher only (at most {NAME_MAX} characters)"
        name = client.gui.add_text(NAME_LABEL, "", hint=hint, order=order + 0.1 if order is not None else None)
        name.on_update(lambda event: self._rename(client, name, event))
        self._name_fields[client.client_id] = name
        if self.hall is not None:
            seat.links.rebase = self.hall.door_base  # links carry the one URL, not this process's port
        seat.on_url = lambda href, _client: self._link_name(client, name, href)
        seat.on_seat = lambda token, sender: self._hello(client, token, sender)
        box = TeacherBox(client.gui, order + 0.2 if order is not None else None)
        box.unlock.on_click(lambda event: self._unlock(client, seat, session, box, event))
        session.commands.listeners.append(seat.panels.show)
        if stage.lesson is not None:
            seat.lessons.choose(stage.lesson.slug)
        session.scene.frame_robot(client)
        return session

    # -- a page that comes back (app.ui.page.seat_token) -------------------------------------------------
    def _hello(self, client: viser.ClientHandle, token: str, sender: object) -> None:
        """The page reported the token its tab kept ('' for none): once per page load."""
        cid = client.client_id
        if getattr(sender, "client_id", None) != cid:
            return
        with self._lock:
            if cid in self._tokens or cid in self._early:
                return  # one report per page
            if cid not in self.by_client:  # its seat is still being admitted: `_admit` hands it on
                self._early[cid] = token
                return
        self._give_token(client, token)

    def _give_token(self, client: viser.ClientHandle, token: str) -> None:
        """The held seat of `token` comes back to this browser, if there is one; either way the page keeps a token."""
        cid = client.client_id
        held = self.holds.claim(token)
        with self._lock:
            session = self.by_client.get(cid)
            kept = token if held is not None and session is not None else new_token()
            copied = token in self._tokens.values()  # a duplicated tab: that run is connected, not gone
            self._tokens[cid] = kept
        client.gui.add_html(keep_token_html(kept))
        if held is None:
            seat = session.seats[0] if session is not None and session.seats else None
            if token and not copied and isinstance(seat, Seat):  # the page had a run here: why it starts anew
                seat.notify(RUN_GONE.format(minutes=self.holds.seconds / 60.0), warning=True)
            return
        if session is None:  # left again meanwhile: keep holding the run
            self.holds.hold(token, held)
            return
        self._resume(client, session, held)

    def _resume(self, client: viser.ClientHandle, session: Session, held: Held) -> None:
        """This browser's new session takes over the held seat's run, number and name."""
        session.commands.adopt(held.session.commands)
        session.runner.waiting = False
        session.redraw()
        seat = session.seats[0] if session.seats else None
        self.roll.resume(client.client_id, held.record, session, seat)
        field = self._name_fields.get(client.client_id)
        if field is not None:
            set_value(field, held.record.name)
        if isinstance(seat, Seat):
            seat.resumed = True
            seat.show_settings()
            seat.notify(WELCOME_BACK.format(t=session.runner.snapshot.t), warning=False)

    # -- names and the teacher ---------------------------------------------------------------------
    def _rename(self, client: viser.ClientHandle, field: viser.GuiTextHandle, event: object) -> None:
        """The student typed a name (kept cleaned: the field shows what the teacher will read)."""
        sender = getattr(event, "client", None)
        if sender is None or sender.client_id != client.client_id:
            return
        kept = self.roll.rename(client.client_id, field.value)
        if kept != field.value:
            set_value(field, kept)

    def _link_name(self, client: viser.ClientHandle, field: viser.GuiTextHandle, href: str) -> None:
        """`?name=Ada` in the page's link: the name box takes it (before the seat joins the roll, it waits)."""
        name = link_name(page_address(href)[1])
        if name is None:
            return
        with self._lock:
            known = self.roll.get(client.client_id) is not None
            if not known:
                self._names[client.client_id] = name
        kept = self.roll.rename(client.client_id, name) if known else clean_name(name)
        set_value(field, kept)

    def _unlock(self, client: viser.ClientHandle, seat: Seat, session: Session, box: TeacherBox, event: object) -> None:
        """The passcode typed in a seat's Teacher folder: right, and that browser gets the Class tab."""
        sender = getattr(event, "client", None)
        if sender is None or sender.client_id != client.client_id:
            return
        typed = box.passcode.value
        set_value(box.passcode, "")  # never leave the passcode on screen
        typed = typed[: PASSCODE_MAX + 1] if isinstance(typed, str) else ""
        with self._lock:
            already = client.client_id in self.teachers
        if already:
            return
        attempt = self.lock.attempt(client.client_id, typed)
        if not attempt.granted:
            seat.notify(attempt.message)
            return
        stage = self._stage
        assert stage is not None
        rooms = self.hall.rooms if self.hall is not None else list
        view = ClassView(client, seat, session, self.roll, stage.lessons, lambda: len(self.line), rooms)
        with self._lock:
            self.teachers[client.client_id] = view
        box.folder.visible = False
        self.watch.add(view)
        view.refresh()
        seat.notify("unlocked: the Class tab shows every seat (your own simulation stays yours)", warning=False)

    def _admit_next(self) -> None:
        """A seat freed up: the first browser in line gets it."""
        with self._lock:
            if len(self.by_client) + len(self._building) >= self.max_sims:
                return
        client = self.line.pop()
        if client is not None and self._stage is not None and self._stage.connected(client.client_id):
            self._admit(client, again=True)
