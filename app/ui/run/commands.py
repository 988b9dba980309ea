"""Commands: what GUI callbacks may do — change settings, load, reset, pause — and nothing more.

It keeps the scenario the GUI shows, validates every change (a bad value becomes a notice on the
status line, never an exception in the server) and forwards it to the SimThread as a command.
Every change bumps `version`, so panels that show the same simulation (presenter mode: one panel
per browser) can tell that they are out of date and re-read `scenario`, `speed`, `spring`, `lesson`.
"""

from __future__ import annotations

import functools
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, TypeVar

from app.control.controllers import CONTROLLERS, is_controller_file
from app.errors import ConfigError, MMLabError
from app.sim.controller_files import ControllerFile
from app.sim.forces import DragSpring
from app.sim.scenario import Scenario
from app.sim.student_loop import CONTROLLER_STATUS_NAME
from app.ui.run.controller_choices import ControllerChoices, reload_notice
from app.ui.run.fair_share import STEP, Allowance, FairShare
from app.ui.run.replay import READ_ONLY, ReplayThread, ReplayTimeline, replay_name
from app.ui.run.sim_thread import SimThread
from app.ui.run.sweep_desk import SweepDesk
from app.ui.run.timeline import Timeline

if TYPE_CHECKING:
    from app.lesson import Lesson

F = TypeVar("F", bound=Callable[..., Any])

#: How long a notice stays on the status line [s].
NOTICE_SECONDS = 8.0
#: Why the Sweep tab is off during a replay.
REPLAY_SWEEPS = "A replay runs no simulation: press *Run this scenario live* first, then sweep around it."
#: Commands waiting for the simulation beyond which new ones are refused (a flood of clicks is
#: refused here, where the callbacks post, instead of queueing for seconds of simulation time).
MAX_BACKLOG = 64
BACKLOG_NOTICE = "too many changes at once: this one was ignored while the simulation catches up"


class Commands:
    """The scenario the GUI edits and the actions on the running simulation; thread-safe.

    The runner may be a `ReplayThread` (`mm-lab serve --replay`): the settings are then read only
    (every change is refused with a notice) until `run_live` replaces it by a live simulation.
    """

    def __init__(self, runner: SimThread, scenario: Scenario) -> None:
        self.runner = runner
        self._lock = threading.Lock()
        self._scenario = scenario
        #: The settings it started with: what a link without a lesson changes (app.ui.panel.links).
        self.start = scenario
        self._notice: tuple[str, bool, float] | None = None
        self.listeners: list[Callable[[Scenario], None]] = []  #: told when a whole scenario is loaded
        self.version = 0  #: +1 at every change of settings, speed, spring or lesson
        self.lesson: Lesson | None = None  #: the lesson loaded last
        self.show_trails = True  #: desired paths and trails drawn (a view setting every panel shares)
        self._compare: str | None = None
        replay = isinstance(runner, ReplayThread)
        #: The controllers offered: the built-ins and the controller file the start scenario names
        #: (a recording's file that the command line did not name is shown, never run).
        self.choices = (ControllerChoices.for_recording if replay else ControllerChoices.for_scenario)(scenario)
        #: Where the views look in the history; branching (app.ui.run.timeline); a replay's: the playhead.
        self.timeline: Timeline = ReplayTimeline(runner) if isinstance(runner, ReplayThread) else Timeline(runner)
        self.sweeps = SweepDesk()  #: the Sweep tab's background sweep on this simulation
        self.shares = FairShare()  #: what each browser's input may cost (app.ui.run.fair_share)
        if replay:
            self.sweeps.disabled = REPLAY_SWEEPS

    @property
    def replay(self) -> ReplayThread | None:
        """The recording replayed (its settings read only), or None: a live run."""
        runner = self.runner
        return runner if isinstance(runner, ReplayThread) else None

    def _writable(self) -> None:
        """Refuse a change of settings during a replay (the panels then show the recording's again)."""
        if self.replay is not None:
            with self._lock:
                self.version += 1  # every panel re-reads the settings: a refused value does not stay shown
            raise ConfigError(READ_ONLY)

    def afford(self, client: Any, allowance: Allowance, cost: float = 1.0) -> None:
        """Refuse (a ConfigError: `guard` makes it a notice) an input `client` cannot pay for now."""
        if not self.shares.spend(client, allowance, cost):
            raise ConfigError(allowance.refusal)

    def _room(self) -> None:
        """Refuse a command while the simulation has a backlog of them (a flood of clicks)."""
        if self.runner.backlog >= MAX_BACKLOG:
            self.shares.refused += 1
            raise ConfigError(BACKLOG_NOTICE)

    @property
    def scenario(self) -> Scenario:
        """The settings the GUI shows (the sim thread applies them within one tick)."""
        return self._scenario

    # -- notices ---------------------------------------------------------------------------------
    def notify(self, message: str, warning: bool = True) -> None:
        """Show `message` on the status line for a few seconds (a warning, or information)."""
        self._notice = (message, warning, time.monotonic())

    @property
    def notice(self) -> str | None:
        """The current notice, or None once it has expired."""
        notice = self._notice
        if notice is None or time.monotonic() - notice[2] > NOTICE_SECONDS:
            return None
        return notice[0]

    @property
    def notice_time(self) -> float:
        """time.monotonic() of the current notice (0 when there is none)."""
        return 0.0 if self._notice is None else self._notice[2]

    @property
    def notice_is_warning(self) -> bool:
        """Whether the current notice is a warning (else information)."""
        return self._notice is None or self._notice[1]

    def guard(self, fn: F) -> F:
        """Wrap a GUI callback: errors become notices, the server carries on."""

        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            try:
                return fn(*args, **kwargs)
            except MMLabError as exc:
                self.notify(str(exc))
            except Exception as exc:
                traceback.print_exc()
                self.notify(f"internal error in {getattr(fn, '__name__', 'callback')}: {exc!r}")
            return None

        return wrapper  # type: ignore[return-value]

    # -- settings --------------------------------------------------------------------------------
    def change(self, **fields: Any) -> Scenario:
        """Change some scenario fields live (validated; a ConfigError propagates to `guard`).

        A new trajectory restarts the run at t = 0: taken mid-run, its X_d(t) is metres from the
        robot (paper -> hold at 15 s: 3 m) and the controller's pull at full gain blows the run up.
        Another controller for a run its controller file stopped restarts it too (the way out of a
        file that hung or crashed, besides Reset and a save).
        """
        self._writable()
        self._room()
        with self._lock:
            scenario = self._scenario.replace(**fields)
            stop = self.runner.snapshot.stop
            rescue = scenario.controller != self._scenario.controller and stop is not None
            rescue = rescue and stop is not None and stop.status == CONTROLLER_STATUS_NAME
            restart = scenario.trajectory != self._scenario.trajectory or rescue
            self._scenario = scenario
            self.version += 1
            # under the lock: two quick changes reach the sim in order
            (self.runner.load if restart else self.runner.update)(scenario)
        if restart:
            self.runner.paused = False
            if rescue:
                self.notify("the run restarted at t = 0 under the controller you chose", warning=False)
            else:
                self.notify(
                    f"trajectory {scenario.trajectory}: the run restarted at t = 0 (a new path starts at its own "
                    "X_d(0); switched mid-run, the reference would jump by metres)",
                    warning=False,
                )
        return scenario

    def load(self, scenario: Scenario, lesson: Lesson | None = None) -> None:
        """A whole new scenario from its initial state (a lesson, or the paper defaults)."""
        self._writable()
        self._room()
        with self._lock:
            self._scenario = scenario
            self.lesson = lesson
            self.version += 1
            self.runner.load(scenario)
        for listener in self.listeners:
            listener(scenario)

    @property
    def compare(self) -> str | None:
        """The comparison twin's controller, or None."""
        return self._compare

    def set_compare(self, controller: str | None, overrides: dict[str, Any] | None = None) -> None:
        """A twin under `controller` runs beside the simulation, both restarted at t = 0 (None: no twin).

        `overrides`: Scenario fields the twin keeps its own (the Sweep tab's "compare with this cell").
        """
        self._writable()
        if controller is not None and controller not in CONTROLLERS and self.choices.file_for(controller) is None:
            raise ConfigError(f"unknown controller {controller!r} to compare with; choose one of {list(CONTROLLERS)}")
        if overrides:
            self._scenario.replace(**overrides)  # a bad value is refused here, not in the sim thread
        self._room()
        with self._lock:
            self._compare = controller
            self.version += 1
            self.runner.compare(controller, overrides)
        self.runner.paused = False

    def restart_reloaded(self, files: Sequence[ControllerFile]) -> None:
        """Controller files this run uses were re-loaded: back to t = 0 under the new version, with a notice."""
        if self.replay is not None:  # nothing runs the file yet: a live run will take the new version
            self.touch()
            return
        self._restart()
        self.notify(*reload_notice(files))
        self.touch()

    def touch(self) -> None:
        """Make every panel re-read the settings (a controller file's name may have changed)."""
        with self._lock:
            self.version += 1

    # -- run control -----------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the scenario's initial state at t = 0 (running; the views show the present)."""
        self._room()
        self._restart()

    def _restart(self) -> None:
        """`reset`, whatever the backlog (a reloaded controller file must take effect)."""
        self.timeline.live()
        self.runner.reset()
        self.runner.paused = False

    def set_paused(self, paused: bool) -> None:
        """Pause or resume (the views show the present again); resuming a stopped run is refused with a notice."""
        if not paused:
            self.timeline.live()
        if not paused and self.runner.snapshot.stop is not None:
            self.notify("the run has stopped; press Reset to start again")
            return
        self.runner.paused = paused

    def step(self, seconds: float = 0.1, client: Any = None) -> None:
        """Pause and advance `seconds` of simulated time (the views show the present again).

        `client`, the browser that asked, pays for it from its STEP allowance (refused past it).
        """
        self._room()
        self.afford(client, STEP, seconds)
        self.timeline.live()
        self.runner.paused = True
        self.runner.step(seconds)

    def set_speed(self, speed: float) -> None:
        """Real time x speed."""
        self.runner.speed = speed
        with self._lock:
            self.version += 1

    @property
    def speed(self) -> float:
        """The requested real-time factor."""
        return self.runner.speed

    @property
    def spring(self) -> DragSpring:
        """The drag handle's spring."""
        return self.runner.spring

    def set_trails(self, show: bool) -> None:
        """Draw the desired paths and the trails (or not)."""
        self.show_trails = bool(show)
        with self._lock:
            self.version += 1

    def set_spring(self, k_s: float, F_max: float) -> None:
        """The drag handle's spring: stiffness k_s [N/m] and force cap F_max [N]."""
        self._writable()
        self.runner.spring = DragSpring(k_s=float(k_s), F_max=float(F_max))
        with self._lock:
            self.version += 1

    # -- a reloaded page's seat ------------------------------------------------------------------
    def adopt(self, other: Commands) -> None:
        """Take over `other`'s run (lab mode: a reloaded page gets its seat back): its simulation, history,
        settings, lesson and view settings; this one's own simulation stops. `other` is not used again."""
        with other._lock:
            runner, timeline, scenario, start = other.runner, other.timeline, other._scenario, other.start
            lesson, trails, compare = other.lesson, other.show_trails, other._compare
        with self._lock:
            old = self.runner
            self.runner, self.timeline, self._scenario, self.start = runner, timeline, scenario, start
            self.lesson, self.show_trails, self._compare = lesson, trails, compare
            self.version += 1
        if old is not runner:
            old.stop(0.5)

    # -- leaving a replay ------------------------------------------------------------------------
    def run_live(self) -> None:
        """Replace the replay by a live run of its scenario from t = 0; the recording stays as the
        translucent twin, in step with it, until Reset."""
        replay = self.replay
        if replay is None:
            raise ConfigError("this is a live run already")
        scenario, name = replay.run.scenario, replay_name(replay.run)
        if is_controller_file(scenario.controller) and self.choices.file_for(scenario.controller) is None:
            raise ConfigError(untrusted_file(scenario.controller, name))
        live = SimThread(scenario, tick=replay.tick, robot=replay.sim.robot, pacer=replay.pacer)
        live.waiting = replay.waiting
        live.on_pull = replay.on_pull
        timeline = Timeline(live)
        note = f"**the recording** {name}: the translucent robot replays it in step with this run (until Reset)"
        timeline.keep_recording(replay.run.recording.data, f"the recording {name}", note)
        with self._lock:
            self.runner, self.timeline = live, timeline
            self._scenario = scenario
            self.version += 1
        if self.sweeps.disabled == REPLAY_SWEEPS:
            self.sweeps.disabled = None
        live.start()
        replay.stop(0.5)
        self.notify(f"running the scenario of {name} live from t = 0; the translucent robot is the recording", False)


def untrusted_file(controller: str, name: str) -> str:
    """Why a recording of a controller file cannot run live here, and the command that lets it."""
    return (
        f"{name} ran the controller file {controller}, and mm-lab runs a controller file only when its command "
        f"line names it: start mm-lab serve --replay {name} --controller {controller} to run it live"
    )
