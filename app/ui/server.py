"""`mm-lab serve`: the viser server, its classroom mode and its render loop.

    app = AppServer(Scenario(), port=0).start()   # non-blocking (tests, notebooks)
    ...
    app.stop()

    serve(Scenario(), host="127.0.0.1", port=8080)  # blocking, Ctrl-C stops it

The mode (`app.ui.modes`: open, presenter or lab) decides who gets which simulation and panel;
the server binds the port, hands browsers arriving and leaving to the mode and runs the
`RenderLoop` over the mode's sessions.

Threads: viser's own (websocket + callback pool), the simulations' (one SimThread each, or one
Pacer for all in lab mode) and the render loop. The render loop only reads snapshots; callbacks
only post to the SimThreads.
"""

from __future__ import annotations

import gc
import socket
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import viser

from app.errors import ConfigError
from app.lesson import Lesson, discover_lessons
from app.model.robot import RobotModel, load_robot
from app.sim import controller_files, supervisor
from app.sim.recording_io import SavedRun
from app.sim.scenario import Scenario
from app.sim.simulation import warm_up
from app.ui.hall import door
from app.ui.hall.hall import Hall
from app.ui.hall.siblings import SiblingPlan
from app.ui.modes import Mode, Stage, make_mode
from app.ui.modes.lab import LabMode
from app.ui.modes.shared import SharedMode
from app.ui.panel.lock import default_mode
from app.ui.run.controller_choices import ControllerChoices
from app.ui.run.controller_watch import FileWatcher
from app.ui.session import Rates
from app.ui.wire import shared_frames
from app.ui.wire.render_loop import RenderLoop

__all__ = ["AppServer", "Rates", "serve"]


class AppServer:
    """The live app. `start()` binds the port and returns at once; `stop()` ends every thread.

    Args:
        scenario: the settings every simulation starts with.
        host, port: where to serve (port 0: any free port).
        mode: 'open', 'presenter' or 'lab'; default `default_mode(host)`.
        passcode: the teacher's passcode, presenter and lab modes (default: a fresh random one, see `passcode`).
        max_sims: lab mode's cap on simultaneous simulations.
        robot: the robot to simulate and draw (default: the paper's, shipped).
        lesson: slug of a lesson to open on.
        lessons: the lessons offered (default: every file in lessons/).
        rates: push rates (default: the mode's).
        wait_for_client: hold a shared simulation while no browser watches.
        replay: a recording to open on instead of a simulation (`mm-lab serve --replay`): every session
            replays it, read only, until *Run this scenario live*; its scenario replaces `scenario`.
        processes: lab mode on this many processes behind the one port (app.ui.hall); `max_sims` is
            shared out among them.
        hall: this server's place in such a lab (given to the processes the first one starts).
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
        replay: SavedRun | None = None,
        processes: int = 1,
        hall: Hall | None = None,
    ) -> None:
        self.replay = replay
        self.scenario = replay.scenario if replay is not None else scenario or Scenario()
        self.host, self._port = host, port
        mode = mode or default_mode(host)
        if processes < 1 or (processes > 1 and (mode != "lab" or replay is not None)):
            raise ConfigError(f"processes must be 1, or more for a live lab (--lab), got {processes} for {mode}")
        if hall is None and processes > 1 and max_sims is not None and max_sims < processes:
            raise ConfigError(
                f"max_sims ({max_sims}) must be at least processes ({processes}): a process per seat or more"
            )
        self.hall = hall if hall is not None else Hall(0, processes) if processes > 1 else None
        #: each process's cap: max_sims shared out (the first ones take the remainder), or the default each
        self._caps = _share(max_sims, processes) if hall is None else [max_sims]
        self.mode: Mode = make_mode(mode, passcode=passcode, max_sims=self._caps[0])
        self.robot = robot
        self.lesson_slug = lesson
        self._lessons = lessons
        self.rates = rates or self.mode.rates
        self.wait_for_client = wait_for_client
        self._halt = threading.Event()
        self.server: viser.ViserServer | None = None
        self.render_loop = RenderLoop(self.mode.sessions, self._watched, self.rates.scene, self._round_buffers)
        #: Re-loads the scenario's controller file when it is saved (sessions restart on it).
        choices = ControllerChoices.for_recording if replay is not None else ControllerChoices.for_scenario
        self.watcher = FileWatcher(choices(self.scenario).files)

    @property
    def passcode(self) -> str | None:
        """The teacher's passcode (presenter and lab modes; None in open mode)."""
        return self.mode.passcode

    # -- life cycle ----------------------------------------------------------------------------
    def start(self) -> AppServer:
        """Load lessons and the robot, let the mode build what it shows first, start serving. Returns self."""
        lessons = list(self._lessons) if self._lessons is not None else _discover()
        robot = self.robot = self.robot or load_robot()
        start_lesson = _find_lesson(lessons, self.lesson_slug) if self.lesson_slug else None
        shared = shared_frames.install()
        hall = self.hall
        if hall is not None and isinstance(self.mode, LabMode):
            self.mode.join_hall(hall)
        with door.serving(hall.door if hall is not None else None):
            self.server = server = viser.ViserServer(host=self.host, port=self._port, verbose=False)
        if shared:
            shared_frames.serve_first(server)
        try:
            server.gui.configure_theme(
                titlebar_content=None,
                control_width="large",
                show_share_button=False,
                brand_color=(30, 90, 220),
            )
            stage = Stage(
                server,
                self.scenario,
                robot,
                lessons,
                start_lesson,
                self.rates,
                self.wait_for_client,
                self.replay,
                self.render_loop.nudge,
            )
            self.mode.open(stage)
            if hall is not None:
                hall.open(self.mode)
                if hall.index == 0:
                    hall.start_siblings(self.port, self._sibling_plan)
        except BaseException:
            if hall is not None:
                hall.close()
            self.mode.close(time.monotonic() + 1.0)
            server.stop()
            raise
        server.on_client_connect(self._client_connected)
        server.on_client_disconnect(self._client_disconnected)
        self.render_loop.start()
        self.watcher.start()
        return self

    def _sibling_plan(self, index: int, port: int) -> SiblingPlan:
        """What lab process `index` starts with: this one's settings, files and limits (app.ui.hall.siblings)."""
        hall, passcode = self.hall, self.passcode
        assert hall is not None and passcode is not None
        return SiblingPlan(
            index=index,
            count=hall.count,
            key=hall.key,
            scenario=self.scenario,
            host=self.host,
            port=port,
            passcode=passcode,
            max_sims=self._caps[index],
            lesson=self.lesson_slug,
            lessons=None if self._lessons is None else tuple(lesson.slug for lesson in self._lessons),
            urdf=None if self.robot is None else str(self.robot.urdf_path),
            rates=self.rates,
            trusted=tuple(str(p) for p in controller_files.trusted_paths()),
            offered=tuple(str(p) for p in controller_files.offered_paths()),
            supervision=supervisor.current(),
        )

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
        hall = self.hall
        if hall is not None:
            hall.halt()  # the other processes stop meanwhile
        self.watcher.stop(max(0.1, deadline - time.monotonic()))
        self.render_loop.stop(max(0.1, deadline - time.monotonic()))
        self.mode.close(deadline)
        if self.server is not None:
            server, self.server = self.server, None
            stopper = threading.Thread(target=server.stop, name="mm-lab-stop", daemon=True)
            stopper.start()
            stopper.join(max(0.1, deadline - time.monotonic()))
        if hall is not None:
            hall.close(max(0.5, deadline - time.monotonic()))

    def __enter__(self) -> AppServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- clients ---------------------------------------------------------------------------------
    def _round_buffers(self) -> shared_frames.RoundBuffers:
        """What a render round writes to: every browser's buffer; with one shared run (presenter, open
        mode) also the shared scene's, and the drivers' are served first and sent at once."""
        server = self.server
        if server is None:
            return shared_frames.RoundBuffers()
        clients = server.get_clients()
        if not isinstance(self.mode, SharedMode):  # lab mode: each seat's scene is its own, all drive
            return shared_frames.RoundBuffers([shared_frames.client_buffer(c) for c in clients.values()])
        drivers = self._drivers()
        ahead = [shared_frames.client_buffer(clients[i]) for i in drivers if i in clients]
        rest = [shared_frames.client_buffer(c) for i, c in clients.items() if i not in drivers]
        shared = shared_frames.server_buffer(server)
        prompt = [shared, *ahead] if shared_frames.set_first(server, drivers) else ahead
        return shared_frames.RoundBuffers([shared, *ahead, *rest], prompt=prompt)

    def _drivers(self) -> frozenset[int]:
        """The browsers that drive a run (the unlocked teacher; everyone in open and lab mode)."""
        return frozenset(
            seat.client.client_id
            for session in self.mode.sessions()
            for seat in session.seats
            if seat.client is not None and not seat.locked
        )

    def _watched(self) -> bool:
        server = self.server
        return server is not None and bool(server.get_clients())

    def _client_connected(self, client: viser.ClientHandle) -> None:
        if not self._halt.is_set():
            self.mode.client_connected(client)

    def _client_disconnected(self, client: viser.ClientHandle) -> None:
        self.mode.client_disconnected(client)


def _share(total: int | None, processes: int) -> list[int | None]:
    """`total` simulations shared out among `processes` (differing by one at most); None: each its default."""
    if total is None:
        return [None] * processes
    base, extra = divmod(total, processes)
    return [base + (1 if k < extra else 0) for k in range(processes)]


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
    replay: SavedRun | None = None,
    processes: int = 1,
) -> None:
    """Run the live app until Ctrl-C (blocking); prints the URL(s) to open (and the passcode) once it is ready."""
    # The first run after installing compiles the kernels (10-30 s): a page opened before that
    # stayed blank, so the URL is printed only once they are compiled (cached: ~0.1 s).
    warm_up(robot)
    app = AppServer(
        scenario,
        host=host,
        port=port,
        lesson=lesson,
        mode=mode,
        passcode=passcode,
        max_sims=max_sims,
        robot=robot,
        replay=replay,
        processes=processes,
    )
    try:
        app.start()
    except OSError as exc:
        raise ConfigError(f"cannot serve on {host}:{port}: {exc}") from exc
    try:  # Ctrl-C may come as soon as the first line is out
        what = "live app" if replay is None else f"replay of {Path(replay.name).name}"
        summary = app.mode.summary() if replay is None else app.mode.summary().replace("simulation", "replay")
        print(f"mm-lab {what} ({summary}): open " + "  or  ".join(app.urls()), flush=True)
        if app.port != port and port != 0:
            print(f"(port {port} was busy; using {app.port})", flush=True)
        if app.passcode is not None:
            where = "Teacher: open the class view" if app.mode.name == "lab" else "Teacher: unlock the controls"
            print(f"teacher passcode: {app.passcode}  (type it under '{where}' in your browser)", flush=True)
        if app.hall is not None:
            ports = ", ".join(str(p) for p in app.hall.ports[1:])
            print(
                f"lab on {app.hall.count} processes: students open the URL above; it sends each page on to "
                f"the process with the fewest seats (ports {app.port}, {ports}: open them too in a firewall)",
                flush=True,
            )
        print("Ctrl-C stops the server.", flush=True)
        while True:
            time.sleep(0.2)
    except KeyboardInterrupt:
        print("\nstopping…", flush=True)
    finally:
        app.stop()
        # Everything is stopped; the interpreter's last collections would walk every object the
        # server made (0.5 s here, over 10 s once on a loaded CI machine): exit without them.
        gc.freeze()
