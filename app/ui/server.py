"""`mm-lab serve`: the viser server, the simulation thread and the render loop, put together.

    lab = LabServer(Scenario(), port=0).start()   # non-blocking (tests, notebooks)
    ...
    lab.stop()

    serve(Scenario(), host="127.0.0.1", port=8080)  # blocking, Ctrl-C stops it

Threads: viser's own (websocket + callback pool), the SimThread (physics at real time x speed)
and one render loop here (scene at `Rates.scene` Hz, plots and trails at `Rates.plots` Hz). The
render loop only reads snapshots; callbacks only post to the SimThread.
"""

from __future__ import annotations

import socket
import sys
import threading
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import viser

from app.errors import ConfigError
from app.lesson import Lesson, discover_lessons
from app.sim.scenario import Scenario
from app.ui.control import LabControl
from app.ui.lessons_view import LessonsView
from app.ui.panels import Panels, build_panels, set_value
from app.ui.plots import WINDOW, Plots
from app.ui.scene import DragEvents, RobotScene
from app.ui.sim_thread import SimThread, Snapshot
from app.ui.status import status_markdown


@dataclass(frozen=True)
class Rates:
    """Push rates to the browser [Hz] (viser coalesces at ~60 Hz, so more only costs CPU)."""

    scene: float = 30.0  #: robot, arrows, handle, camera
    plots: float = 10.0  #: charts and trails
    paths: float = 2.0  #: desired paths
    status: float = 5.0  #: status line and Run-tab readouts


class LabServer:
    """The live app. `start()` binds the port and returns at once; `stop()` ends every thread."""

    def __init__(
        self,
        scenario: Scenario | None = None,
        host: str = "127.0.0.1",
        port: int = 8080,
        *,
        lesson: str | None = None,
        lessons: Sequence[Lesson] | None = None,
        rates: Rates = Rates(),
        wait_for_client: bool = True,
    ) -> None:
        self.scenario = scenario or Scenario()
        self.host, self._port = host, port
        self.lesson_slug = lesson
        self._lessons = lessons
        self.rates = rates
        self.wait_for_client = wait_for_client
        self._halt = threading.Event()
        self._render_thread: threading.Thread | None = None
        self.server: viser.ViserServer | None = None
        self.frames = 0  #: scene frames pushed (benchmarks and tests)
        self._generation = -1
        self._due = {"plots": 0.0, "paths": 0.0, "status": 0.0}
        self.render_errors = 0

    # -- life cycle ----------------------------------------------------------------------------
    def start(self) -> LabServer:
        """Load lessons, build the simulation and the GUI, start serving. Returns self."""
        lessons = list(self._lessons) if self._lessons is not None else _discover()
        self.runner = SimThread(self.scenario)
        self.runner.waiting = self.wait_for_client
        self.control = LabControl(self.runner, self.scenario)
        self.server = server = viser.ViserServer(host=self.host, port=self._port, verbose=False)
        try:
            self._build(server, lessons)
        except BaseException:
            server.stop()
            raise
        self.runner.start()
        self._render_thread = threading.Thread(target=self._render_loop, name="mm-lab-render", daemon=True)
        self._render_thread.start()
        return self

    def _build(self, server: viser.ViserServer, lessons: list[Lesson]) -> None:
        server.gui.configure_theme(
            titlebar_content=None,
            control_width="large",
            show_share_button=False,
            brand_color=(30, 90, 220),
        )
        robot = self.runner.sim.robot
        guard = self.control.guard
        drag = DragEvents(guard(self._drag_start), guard(self._drag_move), guard(self._drag_end))
        self.scene = RobotScene(server, robot, drag)
        self.panels: Panels = build_panels(server, self.control)
        with self.panels.lessons_tab:
            self.lessons = LessonsView(server.gui, lessons, self.control)
        self.control.listeners.append(self.panels.show)
        plot_panel = server.gui.add_panel()
        with plot_panel.add_tab("Plots", viser.Icon.CHART_LINE):
            self.plots = Plots(server.gui)
        plot_panel.dock_left()
        plot_panel.set_width(380)
        server.gui.main_panel.dock_right()
        self.arm_limits = np.asarray(robot.arm_limits, dtype=float)
        if self.lesson_slug:
            self.lessons.choose(self.lesson_slug)  # ConfigError names the known slugs
        server.on_client_connect(self._client_connected)
        server.on_client_disconnect(self._client_disconnected)

    @property
    def port(self) -> int:
        """The port actually bound (port=0 picks a free one)."""
        assert self.server is not None, "start() first"
        return int(self.server.get_port())

    def urls(self) -> list[str]:
        """Addresses to open in a browser."""
        everywhere = self.host in ("0.0.0.0", "::", "")
        hosts = ["127.0.0.1", *_lan_addresses()] if everywhere else [self.host]
        return [f"http://{h}:{self.port}" for h in dict.fromkeys(hosts)]

    def stop(self, timeout: float = 2.0) -> None:
        """Stop rendering, the simulation and the server (bounded by about `timeout` seconds)."""
        deadline = time.monotonic() + timeout
        self._halt.set()
        if self._render_thread is not None:
            self._render_thread.join(max(0.1, deadline - time.monotonic()))
        if hasattr(self, "runner"):
            self.runner.stop(max(0.1, deadline - time.monotonic()))
        if self.server is not None:
            server, self.server = self.server, None
            stopper = threading.Thread(target=server.stop, name="mm-lab-stop", daemon=True)
            stopper.start()
            stopper.join(max(0.1, deadline - time.monotonic()))

    def __enter__(self) -> LabServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- clients and the drag handle -------------------------------------------------------------
    def _client_connected(self, client: viser.ClientHandle) -> None:
        self.runner.waiting = False
        self.scene.frame_robot(client)

    def _client_disconnected(self, client: viser.ClientHandle) -> None:
        if self.wait_for_client and self.server is not None and not self.server.get_clients():
            self.runner.waiting = True

    def _drag_start(self) -> None:
        if self.control.scenario.force != "external":
            self.control.change(force="drag")
            with self.panels.muted():
                set_value(self.panels.force, "drag")
            self.control.notify("force switched to drag: a spring pulls the end-effector to the handle", warning=False)

    def _drag_move(self, position: np.ndarray) -> None:
        self.runner.drag(position)

    def _drag_end(self) -> None:
        self.runner.drag(None)

    # -- the render loop -------------------------------------------------------------------------
    def _render_loop(self) -> None:
        period = 1.0 / self.rates.scene
        while not self._halt.is_set():
            start = time.perf_counter()
            try:
                if self.server is not None and self.server.get_clients():
                    self.render_once(start)
            except Exception:
                self.render_errors += 1
                if self.render_errors <= 5:
                    traceback.print_exc()
            self._halt.wait(max(0.0, period - (time.perf_counter() - start)))

    def render_once(self, now: float | None = None) -> None:
        """One scene frame, plus plots, paths and status when they are due (the render loop's body)."""
        assert self.server is not None, "start() first"
        now = time.perf_counter() if now is None else now
        snap = self.runner.snapshot
        if snap.generation != self._generation:
            self._generation = snap.generation
            self._due = dict.fromkeys(self._due, 0.0)
        with self.server.atomic():
            self.scene.update_robot(snap, self.panels.follow.value)
        self.frames += 1
        due, rates = self._due, self.rates
        if now >= due["plots"]:
            due["plots"] = now + 1.0 / rates.plots
            rows = self.runner.sim.recorder.window(WINDOW)
            self.plots.update(rows, snap.psi_true)
            self.scene.update_trails(rows, self.panels.trails.value)
        if now >= due["paths"]:
            due["paths"] = now + 1.0 / rates.paths
            self.scene.update_paths(snap, self.panels.trails.value)
        if now >= due["status"]:
            due["status"] = now + 1.0 / rates.status
            self._update_status(snap)

    def _update_status(self, snap: Snapshot) -> None:
        p = self.panels
        notice, warning = self.control.notice, self.control.notice_is_warning
        p.status.content = status_markdown(snap, self.arm_limits, notice, notice_icon="⚠️" if warning else "ℹ️")
        p.reset_now.visible = snap.stop is not None
        set_value(p.sim_time, round(snap.t, 2))
        set_value(p.rtf, round(snap.rtf, 2))
        paused = self.runner.paused or snap.stop is not None
        label = "Play" if paused else "Pause"
        if p.play.label != label:
            p.play.label = label
            p.play.icon = viser.Icon.PLAYER_PLAY if paused else viser.Icon.PLAYER_PAUSE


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


def serve(scenario: Scenario, host: str = "127.0.0.1", port: int = 8080, lesson: str | None = None) -> None:
    """Run the live app until Ctrl-C (blocking); prints the URL(s) to open."""
    lab = LabServer(scenario, host=host, port=port, lesson=lesson)
    try:
        lab.start()
    except OSError as exc:
        raise ConfigError(f"cannot serve on {host}:{port}: {exc}") from exc
    try:  # from here on, Ctrl-C at any moment is a clean stop
        print("mm-lab live app: open " + "  or  ".join(lab.urls()), flush=True)
        if lab.port != port and port != 0:
            print(f"(port {port} was busy; using {lab.port})", flush=True)
        print("Ctrl-C stops the server.", flush=True)
        while True:
            time.sleep(0.2)
    except KeyboardInterrupt:
        print("\nstopping…", flush=True)
    finally:
        lab.stop()
