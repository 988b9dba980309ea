"""A session: one simulation (SimThread + Commands) and what shows it (scene, plots, seats).

Open and presenter modes run one session in the server's scope, so every browser sees the same
robot and plots; lab mode runs one session per browser in that client's scope. The render loop
calls `render` of every session; `close` stops the simulation thread and detaches the views.
A session knows its seats only through `SeatView` (what it asks of a control panel): each seat
writes its own widgets.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import viser

from app.model.robot import RobotModel
from app.sim.forces import DragForce
from app.sim.recording_io import SavedRun
from app.sim.scenario import Scenario
from app.ui.page.layout import PageFit
from app.ui.page.page_script import PageChannel
from app.ui.page.presentation import Presentations
from app.ui.panel.keys import KeyHandler
from app.ui.panel.status import status_markdown
from app.ui.run.commands import Commands
from app.ui.run.controller_watch import ReloadFollower
from app.ui.run.pacer import Pacer
from app.ui.run.replay import ReplayThread
from app.ui.run.sim_thread import TICK, SimThread
from app.ui.run.snapshot import Snapshot
from app.ui.view.drag_handle import DragEvents, DragHandle
from app.ui.view.plots import WINDOW, Plots
from app.ui.view.scene import RobotScene, Target
from app.ui.wire import rota


@dataclass(frozen=True)
class Rates:
    """Push rates to the browser [Hz] (viser coalesces at ~60 Hz, so more only costs CPU)."""

    scene: float = 30.0  #: robot, arrows, handle
    camera: float = 30.0  #: follow camera
    plots: float = 10.0  #: charts and trails
    paths: float = 2.0  #: desired paths
    status: float = 5.0  #: status line, Run-tab readouts, panels catching up with other panels


#: Lab mode: every browser has its own scene and plots, so each is pushed less often (measured in
#: benchmarks/bench_lab.py; a 20 Hz robot still moves smoothly).
LAB_RATES = Rates(scene=20.0, camera=5.0, plots=3.0, paths=0.5, status=2.0)
#: Lab mode's simulations are stepped this often [s], all by one Pacer thread (measured in
#: benchmarks/bench_lab.py: 25 ms gave the render loop more room than 20 ms; the drag spring is
#: still re-evaluated every 10 ms of simulated time while the handle is held).
LAB_TICK = 0.025


class SeatView(Protocol):
    """What a session asks of a control panel on it (app.ui.panel.seat.Seat is one)."""

    @property
    def client(self) -> viser.ClientHandle | None:
        """The browser it belongs to, or None for the server's shared panel."""
        ...

    @property
    def follow(self) -> bool:
        """Whether its camera follows the robot."""
        ...

    @property
    def locked(self) -> bool:
        """Whether it only watches (a presenter-mode viewer): its panel and camera get their turn."""
        ...

    @property
    def keys(self) -> dict[str, KeyHandler]:
        """Its keyboard shortcuts (token -> handler; the session adds p, presentation mode)."""
        ...

    on_size: Callable[[int, int, Any], None] | None  #: hears each page size report (w, h [CSS px], client)

    def page_size(self, client_id: int) -> tuple[int, int] | None:
        """The size [CSS px] of this browser's page, if it reported one."""
        ...

    def page_channel(self, gui: viser.GuiApi) -> PageChannel:
        """Its page script's channel again, in another panel (keys while its own is minimized)."""
        ...

    def refresh(self, snap: Snapshot, arm_limits: np.ndarray, scored: np.ndarray | None) -> None:
        """Status line, readouts, challenge score (`scored`: the rows it counts), settings changed elsewhere."""
        ...

    def show_settings(self) -> None:
        """Show the shared settings now (they changed outside every panel, e.g. by a grab of the handle)."""
        ...

    def close(self) -> None:
        """The browser left: ignore anything still in flight."""
        ...


class Session:
    """One simulation and its views in `target`'s scope (the server: shared; a client: its own).

    Args:
        target: where the scene and plots live.
        scenario: the settings it starts with.
        robot: the robot simulated and drawn.
        own_handle: give the scene its own drag handle (presenter mode gives it per seat instead).
        rates: push rates of the render loop.
        tick: the simulation thread's pacing period [s].
        pacer: the thread that steps this simulation with others (lab mode); None: a thread of its own.
        replay: a recording to replay instead of a simulation (`mm-lab serve --replay`; `scenario`
            is then its scenario), until *Run this scenario live* (`Commands.run_live`).
    """

    def __init__(
        self,
        target: Target,
        scenario: Scenario,
        robot: RobotModel,
        *,
        own_handle: bool = True,
        rates: Rates = Rates(),
        tick: float = TICK,
        pacer: Pacer | None = None,
        replay: SavedRun | None = None,
    ) -> None:
        self.target = target
        self.rates = rates
        period = pacer.period if pacer else tick
        runner = (
            SimThread(scenario, tick=period, robot=robot, pacer=pacer)
            if replay is None
            else ReplayThread(replay, tick=period, robot=robot, pacer=pacer)
        )
        self.commands = Commands(runner, scenario)
        self.follower = ReloadFollower(self.commands)  #: restarts the run when its controller file is saved
        self.seats: list[SeatView] = []
        self._seats_lock = threading.Lock()
        self.closed = False
        self.frames = 0  #: scene frames pushed (benchmarks and tests)
        self.render_failures = 0  #: render() calls in a row that raised
        self._generation: tuple[int, int] = (0, -1)  #: (id of the session shown, its generation)
        #: Another session whose run this one's scene and charts show, read only (lab mode's spotlight), or None.
        self.spotlight: Session | None = None
        self._cursor: float | None = None  #: the timeline's cursor last drawn
        self._handles = True  #: drag handles shown (not during a replay: no force reaches a recording)
        self._due = {"camera": 0.0, "plots": 0.0, "paths": 0.0, "status": 0.0}
        self._panel_rota = rota.Rota()
        self.scene = RobotScene(target, robot, self._drag_events() if own_handle else None, viewers=self.viewers)
        plot_panel = target.gui.add_panel()
        with plot_panel.add_tab("Plots", viser.Icon.CHART_LINE):
            self.plots = Plots(target.gui)
        plot_panel.dock_left()
        plot_panel.set_width(380)
        target.gui.main_panel.dock_right()
        #: Browsers in presentation mode (key p): their own large charts, this session's data.
        self.presentations = Presentations(plot_panel._placement_uuid)
        #: The panels narrowed on small pages, per browser.
        self.page_fit = PageFit(plot_panel._placement_uuid)
        self.arm_limits = np.asarray(robot.arm_limits, dtype=float)

    @property
    def runner(self) -> SimThread:
        """The simulation thread (a `ReplayThread` while replaying a recording)."""
        return self.commands.runner

    # -- seats -----------------------------------------------------------------------------------
    def add_seat(self, seat: SeatView) -> None:
        # A view of this browser's page, like follow: no gate (a locked viewer may present too).
        seat.keys["p"] = lambda client: self.presentations.toggle(
            client, None if client is None else seat.page_size(client.client_id), seat.page_channel
        )
        seat.on_size = self._page_size
        with self._seats_lock:
            self.seats = [*self.seats, seat]

    def remove_seat(self, seat: SeatView) -> None:
        seat.close()
        with self._seats_lock:
            self.seats = [s for s in self.seats if s is not seat]
        if seat.client is not None:
            self.forget(seat.client.client_id)

    def forget(self, client_id: int) -> None:
        """A browser left: its camera state, its presentation panel and its page's size go."""
        self.scene.forget(client_id)
        self.presentations.forget(client_id)
        self.page_fit.forget(client_id)

    def _page_size(self, width: int, height: int, client: Any) -> None:
        self.page_fit.fit(width, height, client)
        self.presentations.resize(width, height, client)

    def _refreshed(self, seats: list[SeatView]) -> list[SeatView]:
        """The seats whose panels are refreshed now: every driving one, the locked ones in turn (app.ui.wire.rota)."""
        locked = [s for s in seats if s.locked]
        turns = rota.per_call(rota.PANEL_REFRESHES, self.rates.status)
        return [s for s in seats if not s.locked] + self._panel_rota.turn(locked, turns)

    def viewers(self) -> Iterator[tuple[viser.ClientHandle, bool]]:
        """(client, follow?) for every browser watching this session."""
        for seat in self.seats:
            follow = seat.follow
            if seat.client is not None:
                yield seat.client, follow
            elif isinstance(self.target, viser.ViserServer):
                for client in self.target.get_clients().values():
                    yield client, follow

    def give_handle(self, client: viser.ClientHandle) -> None:
        """A drag handle in this client's scene only (presenter mode: the unlocked teacher)."""
        if client.client_id not in self.scene.extra_handles:
            handle = DragHandle(client.scene, self.scene.ee_height, self._drag_events())
            handle.visible = self._handles
            self.scene.extra_handles[client.client_id] = handle

    def take_handle(self, client: viser.ClientHandle) -> None:
        """Remove the client's drag handle again."""
        handle = self.scene.extra_handles.pop(client.client_id, None)
        if handle is not None:
            if handle.dragging:
                self.drag_end()
            handle.remove()

    # -- the drag handle -------------------------------------------------------------------------
    def _drag_events(self) -> DragEvents:
        guard = self.commands.guard
        return DragEvents(guard(self.drag_start), guard(self.drag_move), self.drag_end)

    def drag_start(self) -> None:
        if self.commands.scenario.force != DragForce.name:
            replaced = self.commands.scenario.force
            self.commands.change(force="drag")
            for seat in self.seats:
                seat.show_settings()
            self.commands.notify(
                f"the drag replaces the {replaced} force (Force tab: choose it again after the release)", warning=False
            )

    def drag_move(self, position: np.ndarray, offset: np.ndarray) -> None:
        self.runner.drag(position, offset)

    def drag_end(self) -> None:
        self.runner.drag(None)

    def _show_handles(self, shown: bool) -> None:
        """Show or hide every drag handle (hidden while a recording is replayed)."""
        if shown == self._handles:
            return
        self._handles = shown
        for handle in (self.scene.drag_handle, *self.scene.extra_handles.values()):
            if handle is not None:
                handle.visible = shown

    # -- life cycle ------------------------------------------------------------------------------
    def start(self) -> Session:
        self.runner.start()
        return self

    def detach(self) -> None:
        """Its page left but its run is held (lab mode, app.ui.page.seat_token): the views stop, the
        simulation waits (no step, no CPU) until another session adopts its `commands` or it is closed."""
        self.closed = True
        for seat in self.seats:
            seat.close()
        self.commands.sweeps.stop()
        self.runner.waiting = True

    def redraw(self) -> None:
        """Push everything again at the next frame (the run shown was replaced: `Commands.adopt`)."""
        self._generation = (0, -1)
        self._due = dict.fromkeys(self._due, 0.0)

    def close(self, timeout: float = 2.0) -> None:
        """Stop the simulation thread; the render loop skips this session from now on."""
        self.closed = True
        for seat in self.seats:
            seat.close()
        self.commands.sweeps.stop()
        self.runner.stop(timeout)

    # -- rendering (the server's render loop) ----------------------------------------------------
    def render(self, now: float | None = None) -> None:
        """One scene frame, plus plots, paths and status when they are due."""
        if self.closed:
            return
        now = time.perf_counter() if now is None else now
        self.follower.poll(now)
        own = self.runner.current()  # marked when it should advance and does not (honest status)
        shown = self.spotlight if self.spotlight is not None and not self.spotlight.closed else self
        live = own if shown is self else shown.runner.current()
        view = shown.commands.timeline.view(live)  # the instant shown: the present, or the timeline's cursor
        snap = view.snap
        if (id(shown), snap.generation) != self._generation:
            self._generation = (id(shown), snap.generation)
            self._due = dict.fromkeys(self._due, 0.0)
        if view.held != self._cursor:  # scrubbed: the desired paths (2 Hz) follow at once
            self._cursor = view.held
            self._due["paths"] = 0.0
        due, rates = self._due, self.rates
        camera = now >= due["camera"]
        if camera:
            due["camera"] = now + 1.0 / rates.camera
            self.scene.camera.drivers = {s.client.client_id for s in self.seats if s.client and not s.locked}
            self.scene.camera.writes_per_call = rota.per_call(rota.CAMERA_WRITES, rates.camera)
        # One atomic block per session and frame: viser wakes its event loop once (at the end),
        # not once per message; every wake-up costs a GIL hand-over, and with one thread per
        # student those add up (benchmarks/bench_lab.py).
        with self.target.atomic():
            self._show_handles(self.commands.replay is None)
            self.scene.update_robot(snap, follow=camera)
            self.scene.update_twin(snap.twin)
            self.frames += 1
            trails = self.commands.show_trails
            if now >= due["plots"]:
                due["plots"] = now + 1.0 / rates.plots
                rows, twin_rows = view.windows(WINDOW)
                self.plots.update(rows, snap.psi_true, twin_rows)
                self.presentations.update(rows, snap.psi_true)
                self.scene.update_trails(rows, trails)
                if self.scene.twin is not None and twin_rows is not None:
                    self.scene.twin.update_trail(twin_rows, trails)
            if now >= due["paths"]:
                due["paths"] = now + 1.0 / rates.paths
                self.scene.update_paths(snap, trails)
            if now >= due["status"]:
                due["status"] = now + 1.0 / rates.status
                lesson = self.commands.lesson
                scored = self.runner.sim.recorder.array() if lesson and lesson.challenge_bound else None
                for seat in self._refreshed(self.seats):
                    seat.refresh(own, self.arm_limits, scored)
                if self.presentations.active():
                    self.presentations.show_status(status_markdown(live, self.arm_limits))
