"""`mm-lab serve`: the viser server, its sessions (simulation + views) and the render loop.

    lab = LabServer(Scenario(), port=0).start()   # non-blocking (tests, notebooks)
    ...
    lab.stop()

    serve(Scenario(), host="127.0.0.1", port=8080)  # blocking, Ctrl-C stops it

Three modes (`app.ui.lock.MODES`):
- open (the default on 127.0.0.1): one simulation, one panel shared by every browser;
- presenter (the default on any other address): one simulation everyone watches; each browser
  has its own panel, locked until the teacher types the passcode printed in the terminal; viewers
  keep their camera, the plots and the downloads;
- lab (`--lab`): every browser gets its own simulation, scene and panel (viser's per-client API),
  created when it connects and stopped when it leaves, at most `max_sims` at once (the next
  browsers wait in line with a message saying so).

Threads: viser's own (websocket + callback pool), one SimThread per session (physics at real time
x speed) and one render loop here that renders every session in turn. The render loop only reads
snapshots; callbacks only post to the SimThreads.
"""

from __future__ import annotations

import socket
import sys
import threading
import time
import traceback
from collections.abc import Sequence

import viser

from app.errors import ConfigError
from app.lesson import Lesson, discover_lessons
from app.model.robot import RobotModel, load_robot
from app.sim.scenario import Scenario
from app.sim.simulation import warm_up
from app.ui.control import LabControl
from app.ui.lessons_view import LessonsView
from app.ui.lock import MODES, PasscodeLock, default_mode, make_passcode
from app.ui.panels import Panels
from app.ui.plots import Plots
from app.ui.scene import RobotScene
from app.ui.seat import LAB_BANNER, Seat
from app.ui.session import LAB_RATES, LAB_TICK, Rates, Session
from app.ui.sim_thread import Pacer, SimThread

__all__ = ["DEFAULT_MAX_SIMS", "LabServer", "Rates", "serve"]

#: Lab mode: simulations at once unless --max-sims says otherwise (measured: benchmarks/bench_lab.py).
DEFAULT_MAX_SIMS = 20
#: A session whose render fails this many times in a row is no longer rendered.
RENDER_FAILURES = 10


def lab_full_markdown(max_sims: int, position: int) -> str:
    """What a browser that finds every lab seat taken reads (numbers only: nothing a client sent)."""
    return (
        f"### The lab is full\n\nThis server runs at most **{max_sims}** simulations at once (one per open "
        f"browser tab), and all are in use. You are **number {position}** in line: this page starts "
        "your own simulation as soon as someone closes theirs. Closing a tab you do not use frees a seat."
    )


class LabServer:
    """The live app. `start()` binds the port and returns at once; `stop()` ends every thread.

    Args:
        scenario: the settings every simulation starts with.
        host, port: where to serve (port 0: any free port).
        mode: 'open', 'presenter' or 'lab'; default `default_mode(host)`.
        passcode: presenter mode's passcode (default: a fresh random one, see `passcode`).
        max_sims: lab mode's cap on simultaneous simulations.
        robot: the robot to simulate and draw (default: the paper's, shipped).
        lesson: slug of a lesson to open on.
        lessons: the lessons offered (default: every file in lessons/).
        rates: push rates (default: Rates(), lab mode LAB_RATES).
        wait_for_client: hold a shared simulation while no browser watches.
    """

    def __init__(
        self,
        scenario: Scenario | None = None,
        host: str = "127.0.0.1",
        port: int = 8080,
        *,
        mode: str | None = None,
        passcode: str | None = None,
        max_sims: int | None = None,
        robot: RobotModel | None = None,
        lesson: str | None = None,
        lessons: Sequence[Lesson] | None = None,
        rates: Rates | None = None,
        wait_for_client: bool = True,
    ) -> None:
        self.scenario = scenario or Scenario()
        self.host, self._port = host, port
        self.mode = mode or default_mode(host)
        if self.mode not in MODES:
            raise ConfigError(f"unknown mode {self.mode!r}; choose one of {list(MODES)}")
        if max_sims is not None and max_sims < 1:
            raise ConfigError(f"max_sims must be >= 1, got {max_sims}")
        self.max_sims = max_sims or DEFAULT_MAX_SIMS
        self.lock = PasscodeLock(passcode or make_passcode()) if self.mode == "presenter" else None
        self.robot = robot
        self.lesson_slug = lesson
        self._lessons = lessons
        self.rates = rates or (LAB_RATES if self.mode == "lab" else Rates())
        self.wait_for_client = wait_for_client
        self._halt = threading.Event()
        self._render_thread: threading.Thread | None = None
        self.server: viser.ViserServer | None = None
        self.shared: Session | None = None  #: the one session of open and presenter modes
        self.sessions: dict[int, Session] = {}  #: lab mode: client id -> its session
        self._building: set[int] = set()  #: lab mode: client ids whose session is being built
        self.pacer = Pacer(LAB_TICK) if self.mode == "lab" else None  #: lab mode: steps every simulation
        self.seats: dict[int, Seat] = {}  #: presenter mode: client id -> its seat
        self.waiting_line: list[viser.ClientHandle] = []  #: lab mode: browsers waiting for a free seat
        self._line_notes: dict[int, viser.GuiMarkdownHandle] = {}
        self._clients_lock = threading.Lock()
        self.render_errors = 0
        self.rounds = 0  #: render-loop rounds (benchmarks)

    @property
    def passcode(self) -> str | None:
        """Presenter mode's passcode (None in the other modes)."""
        return None if self.lock is None else self.lock.passcode

    # -- life cycle ----------------------------------------------------------------------------
    def start(self) -> LabServer:
        """Load lessons and the robot, build the shared session (if any), start serving. Returns self."""
        self.lessons_list = list(self._lessons) if self._lessons is not None else _discover()
        self.robot = self.robot or load_robot()
        start_lesson = _find_lesson(self.lessons_list, self.lesson_slug) if self.lesson_slug else None
        self.server = server = viser.ViserServer(host=self.host, port=self._port, verbose=False)
        try:
            server.gui.configure_theme(
                titlebar_content=None,
                control_width="large",
                show_share_button=False,
                brand_color=(30, 90, 220),
            )
            if self.mode != "lab":
                self._build_shared(server, start_lesson)
            else:
                server.scene.world_axes.visible = False
                server.gui.main_panel.dock_right()
        except BaseException:
            server.stop()
            raise
        server.on_client_connect(self._client_connected)
        server.on_client_disconnect(self._client_disconnected)
        if self.shared is not None:
            self.shared.start()
        self._render_thread = threading.Thread(target=self._render_loop, name="mm-lab-render", daemon=True)
        self._render_thread.start()
        return self

    def _build_shared(self, server: viser.ViserServer, lesson: Lesson | None) -> None:
        assert self.robot is not None
        session = Session(server, self.scenario, self.robot, own_handle=self.mode == "open", rates=self.rates)
        session.runner.waiting = self.wait_for_client
        self.shared = session
        if self.mode == "open":
            seat = Seat(server.gui, session, self.lessons_list)
            session.add_seat(seat)
            session.control.listeners.append(seat.panels.show)
            if lesson is not None:
                seat.lessons.choose(lesson.slug)
        elif lesson is not None:
            session.control.load(lesson.scenario, lesson)

    @property
    def port(self) -> int:
        """The port actually bound (port=0 picks a free one)."""
        assert self.server is not None, "start() first"
        return int(self.server.get_port())

    def clients(self) -> dict[int, viser.ClientHandle]:
        """The browsers connected now, by client id."""
        assert self.server is not None, "start() first"
        return self.server.get_clients()

    def urls(self) -> list[str]:
        """Addresses to open in a browser."""
        everywhere = self.host in ("0.0.0.0", "::", "")
        hosts = ["127.0.0.1", *_lan_addresses()] if everywhere else [self.host]
        return [f"http://{h}:{self.port}" for h in dict.fromkeys(hosts)]

    def stop(self, timeout: float = 2.0) -> None:
        """Stop rendering, every simulation and the server (bounded by about `timeout` seconds)."""
        deadline = time.monotonic() + timeout
        self._halt.set()
        if self._render_thread is not None:
            self._render_thread.join(max(0.1, deadline - time.monotonic()))
        with self._clients_lock:
            sessions = [*self.sessions.values(), *([self.shared] if self.shared is not None else [])]
            self.sessions.clear()
        for session in sessions:
            session.closed = True
            session.runner.stop(0.0)  # signal all first, then wait
        for session in sessions:
            session.close(max(0.1, deadline - time.monotonic()))
        if self.pacer is not None:
            self.pacer.stop(max(0.1, deadline - time.monotonic()))
        if self.server is not None:
            server, self.server = self.server, None
            stopper = threading.Thread(target=server.stop, name="mm-lab-stop", daemon=True)
            stopper.start()
            stopper.join(max(0.1, deadline - time.monotonic()))

    def __enter__(self) -> LabServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- the shared session's parts (open and presenter modes; tests and benchmarks) -------------
    def _one(self) -> Session:
        assert self.shared is not None, f"{self.mode} mode has no shared session"
        return self.shared

    @property
    def runner(self) -> SimThread:
        return self._one().runner

    @property
    def control(self) -> LabControl:
        return self._one().control

    @property
    def scene(self) -> RobotScene:
        return self._one().scene

    @property
    def plots(self) -> Plots:
        return self._one().plots

    @property
    def frames(self) -> int:
        return self._one().frames

    @property
    def seat(self) -> Seat:
        """Open mode's one shared panel."""
        seats = self._one().seats
        assert seats and seats[0].client is None, "only open mode has one shared panel"
        return seats[0]

    @property
    def panels(self) -> Panels:
        return self.seat.panels

    @property
    def lessons(self) -> LessonsView:
        return self.seat.lessons

    def render_once(self, now: float | None = None) -> None:
        """One round of the render loop over the shared session."""
        self._one().render(now)

    def _drag_start(self) -> None:
        self._one().drag_start()

    def _drag_move(self, position: object) -> None:
        self._one().drag_move(position)  # type: ignore[arg-type]

    def _drag_end(self) -> None:
        self._one().drag_end()

    # -- clients ---------------------------------------------------------------------------------
    def _connected(self, client_id: int) -> bool:
        return self.server is not None and client_id in self.server.get_clients()

    def _client_connected(self, client: viser.ClientHandle) -> None:
        if self._halt.is_set():
            return
        if self.mode == "lab":
            self._admit(client)
            return
        session = self._one()
        if self.mode == "presenter":
            seat = Seat(
                client.gui,
                session,
                self.lessons_list,
                client=client,
                passcode=self.lock,
                on_lock_change=self._lock_changed,
            )
            with self._clients_lock:
                if not self._connected(client.client_id):
                    return  # left while its panel was being built
                self.seats[client.client_id] = seat
                session.add_seat(seat)
        session.runner.waiting = False
        session.scene.frame_robot(client)

    def _lock_changed(self, seat: Seat, locked: bool) -> None:
        if seat.client is None or self.shared is None:
            return
        if locked:
            self.shared.take_handle(seat.client)
        else:
            self.shared.give_handle(seat.client)

    def _client_disconnected(self, client: viser.ClientHandle) -> None:
        cid = client.client_id
        if self.mode == "lab":
            with self._clients_lock:
                session = self.sessions.pop(cid, None)
                self.waiting_line = [c for c in self.waiting_line if c.client_id != cid]
                self._line_notes.pop(cid, None)
            if session is not None:
                session.close()
                self._admit_next()
            self._renumber_line()
            return
        shared = self._one()
        with self._clients_lock:
            seat = self.seats.pop(cid, None)
        if seat is not None:
            shared.remove_seat(seat)
        shared.scene.forget(cid)
        if self.lock is not None:
            self.lock.forget(cid)
        if self.wait_for_client and self.server is not None and not self.server.get_clients():
            shared.runner.waiting = True

    # -- lab mode: one session per browser -------------------------------------------------------
    def _admit(self, client: viser.ClientHandle) -> None:
        """Give a browser its own session, or a place in line when max_sims are running."""
        cid = client.client_id
        with self._clients_lock:
            if len(self.sessions) + len(self._building) >= self.max_sims:
                self.waiting_line.append(client)
                self._line_notes[cid] = client.gui.add_markdown(
                    lab_full_markdown(self.max_sims, len(self.waiting_line))
                )
                return
            self._building.add(cid)  # counts toward max_sims while it is built
        session: Session | None = None
        try:
            session = self._build_lab_session(client)
        except Exception as exc:  # one broken session must not take the server down
            traceback.print_exc()
            client.gui.add_markdown(
                f"**mm-lab could not start your simulation** ({type(exc).__name__}); reload the page."
            )
        with self._clients_lock:
            self._building.discard(cid)
            keep = session is not None and self._connected(cid) and not self._halt.is_set()
            if keep and session is not None:
                self.sessions[cid] = session
        if keep and session is not None:
            session.start()
            return
        if session is not None:
            session.close()  # the browser left while its session was built
        self._admit_next()

    def _build_lab_session(self, client: viser.ClientHandle) -> Session:
        assert self.robot is not None
        note = self._line_notes.pop(client.client_id, None)
        if note is not None:
            note.remove()
        session = Session(client, self.scenario, self.robot, rates=self.rates, pacer=self.pacer)
        seat = Seat(client.gui, session, self.lessons_list, client=client, banner=LAB_BANNER)
        session.add_seat(seat)
        session.control.listeners.append(seat.panels.show)
        if self.lesson_slug:
            seat.lessons.choose(self.lesson_slug)
        session.scene.frame_robot(client)
        return session

    def _admit_next(self) -> None:
        """A seat freed up: the first browser in line gets it."""
        with self._clients_lock:
            if not self.waiting_line or len(self.sessions) >= self.max_sims:
                return
            client = self.waiting_line.pop(0)
        if self._connected(client.client_id):
            self._admit(client)
        self._renumber_line()

    def _renumber_line(self) -> None:
        with self._clients_lock:
            line = list(self.waiting_line)
            notes = dict(self._line_notes)
        for i, client in enumerate(line):
            note = notes.get(client.client_id)
            if note is not None:
                note.content = lab_full_markdown(self.max_sims, i + 1)

    def all_sessions(self) -> list[Session]:
        """Every live session (lab mode: one per admitted browser)."""
        with self._clients_lock:
            sessions = list(self.sessions.values())
        return sessions if self.shared is None else [self.shared]

    # -- the render loop -------------------------------------------------------------------------
    def _render_loop(self) -> None:
        period = 1.0 / self.rates.scene
        while not self._halt.is_set():
            start = time.perf_counter()
            try:
                if self.server is not None and self.server.get_clients():
                    self._render_round(start)
            except Exception:
                self.render_errors += 1
                if self.render_errors <= 5:
                    traceback.print_exc()
            self._halt.wait(max(0.0, period - (time.perf_counter() - start)))

    def _render_round(self, now: float) -> None:
        """Render every session once (a function of its own: no local outlives the round and keeps
        a departed browser's session alive)."""
        for session in self.all_sessions():
            if self._halt.is_set():
                break
            try:
                session.render(now)
                session.render_failures = 0
            except Exception:  # one broken session must not stop the others
                self.render_errors += 1
                session.render_failures += 1
                if self.render_errors <= 5:
                    traceback.print_exc()
                if session.render_failures >= RENDER_FAILURES:
                    session.closed = True  # its views are gone (e.g. the tab closed mid-frame)
        self.rounds += 1


def _find_lesson(lessons: Sequence[Lesson], slug: str) -> Lesson:
    for lesson in lessons:
        if lesson.slug == slug:
            return lesson
    raise ConfigError(f"unknown lesson {slug!r}; choose one of {[lesson.slug for lesson in lessons]}")


def _discover() -> list[Lesson]:
    """The lessons in lessons/, or none (with a warning) when a lesson file is broken."""
    try:
        return discover_lessons()
    except Exception as exc:
        print(f"mm-lab: warning: lessons not loaded: {exc}", file=sys.stderr)
        return []


def _lan_addresses() -> list[str]:
    """This machine's outward-facing IPv4 address, if any (no packet is sent)."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("10.255.255.255", 1))
            return [str(s.getsockname()[0])]
    except OSError:
        return []


def serve(
    scenario: Scenario,
    host: str = "127.0.0.1",
    port: int = 8080,
    lesson: str | None = None,
    *,
    mode: str | None = None,
    passcode: str | None = None,
    max_sims: int | None = None,
    robot: RobotModel | None = None,
) -> None:
    """Run the live app until Ctrl-C (blocking); prints the URL(s) to open (and the passcode) once it is ready."""
    # The first run after installing compiles the kernels (10-30 s): a page opened before that
    # stayed blank, so the URL is printed only once they are compiled (cached: ~0.1 s).
    warm_up(robot)
    lab = LabServer(
        scenario, host=host, port=port, lesson=lesson, mode=mode, passcode=passcode, max_sims=max_sims, robot=robot
    )
    try:
        lab.start()
    except OSError as exc:
        raise ConfigError(f"cannot serve on {host}:{port}: {exc}") from exc
    try:  # Ctrl-C may come as soon as the first line is out
        what = {
            "open": "open mode: every browser drives the one simulation",
            "presenter": "presenter mode: everyone watches, the teacher unlocks the controls",
            "lab": f"lab mode: one simulation per browser, at most {lab.max_sims}",
        }[lab.mode]
        print(f"mm-lab live app ({what}): open " + "  or  ".join(lab.urls()), flush=True)
        if lab.port != port and port != 0:
            print(f"(port {port} was busy; using {lab.port})", flush=True)
        if lab.passcode is not None:
            print(
                f"teacher passcode: {lab.passcode}  (type it under 'Teacher: unlock the controls' in your browser)",
                flush=True,
            )
        print("Ctrl-C stops the server.", flush=True)
        while True:
            time.sleep(0.2)
    except KeyboardInterrupt:
        print("\nstopping…", flush=True)
    finally:
        lab.stop()
