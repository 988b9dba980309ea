"""The notebook API: a `Lab` made from a lesson or settings; run it headless, show it live, grade it.

    lab = Lab(lesson=5)                          # or Lab(controller="estimated", duration=10, K=100)
    run = lab.run(duration=4)                    # headless: run["e_x_ee"], run.frame, run.summary
    lab.figure()                                 # the paper-style figure of the last run
    lab.show()                                   # the live app in the output cell
    lab = Lab(controller=control)                # control(obs) defined in a cell, with n_states
    lab.grade(lesson=5)                          # the exercise's grade table; .results, .score

Settings are checked as `mm-lab run` checks its flags (`app.cli.scenario_options.scenario_from_settings`).
A controller defined in a cell runs as a controller file (`app.notebook.cell`): supervised, in a
worker process, never in the kernel; running its cell again swaps it in, live too. The live app is
the same `AppServer` as `mm-lab serve`'s, in a thread of the kernel (one per Lab, `close()` ends
it), opened through Jupyter's proxy when the kernel runs under a Jupyter server (`app.notebook.proxy`).
"""

from __future__ import annotations

import html
import sys
import tempfile
import weakref
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from app.control.controllers import is_controller_file
from app.errors import MMLabError
from app.grading import Result, find_exercise, grade, table
from app.lesson import Lesson, discover_lessons
from app.model.robot import RobotModel, load_robot
from app.notebook.cell import CellController, CellError, is_file_function
from app.notebook.kernel import Live, ipython, no_viser_banner
from app.notebook.proxy import app_url, jupyter_base_url, proxy_available
from app.sim.claims import convergence, summarize
from app.sim.controller_files import ControllerFile, trust
from app.sim.recorder import COLUMNS, Recording
from app.sim.scenario import Scenario

#: The live view's height in the output cell [CSS px].
VIEW_HEIGHT = 640


@dataclass(frozen=True)
class Run:
    """A headless run: the recording (CSV columns by name), its summary and the controller's claims."""

    recording: Recording
    summary: Mapping[str, Any]
    columns: Mapping[str, np.ndarray]  #: read-only arrays, the CSV's column names

    @classmethod
    def of(cls, rec: Recording) -> Run:
        """The Run of a recording, its summary made as `mm-lab run --summary` makes it."""
        summary = summarize(rec)
        summary["claims"] = [c.__dict__ for c in convergence(rec)]
        summary["scenario"] = rec.scenario
        if rec.spec is not None and rec.spec.from_file:
            summary["controller_name"] = rec.spec.title
        columns = {name: _read_only(rec.data[:, i]) for i, name in enumerate(COLUMNS)}
        return cls(rec, MappingProxyType(summary), MappingProxyType(columns))

    def __getitem__(self, column: str) -> np.ndarray:
        """One signal by its CSV name, e.g. run["f_x_hat"]."""
        if column not in self.columns:
            raise KeyError(f"no column {column!r}; the columns: {', '.join(COLUMNS)}")
        return self.columns[column]

    @property
    def status(self) -> str:
        """'ok', or why the run stopped early ('diverged', 'controller_error', ...)."""
        return self.recording.status

    @property
    def converged(self) -> bool:
        """Whether every claim of the controller holds (`mm-lab run --assert-converged`)."""
        return self.status == "ok" and all(c["passed"] for c in self.summary["claims"])

    @property
    def frame(self) -> Any:
        """The recording as a pandas DataFrame, the CSV's columns (needs pandas: the notebook extra)."""
        try:
            import pandas as pd
        except ImportError:
            raise MMLabError("Run.frame needs pandas: pip install 'mm-lab[notebook]' (or pandas)") from None
        return pd.DataFrame(self.recording.data, columns=list(COLUMNS))

    def write_csv(self, path: str | Path) -> None:
        """The CSV `mm-lab run --out` writes (replayable with `mm-lab serve --replay`)."""
        self.recording.write_csv(path)

    def __repr__(self) -> str:
        s = self.summary
        lines = [f"mm-lab run: {s['t_end']:g} s, status {s['status']} ({s['message']})"]
        if "controller_name" in s:
            lines.append(f"controller: {s['controller_name']}")
        lines.append(f"end-effector error: final {s['final_e_ee']:.3e} m, RMS {s['rms_e_ee']:.3e} m")
        lines.append(f"final |F - F_hat|: {s['final_force_error']:.3e} N")
        lines += [f"claim: {c['name']}: {'PASS' if c['passed'] else 'FAIL'}" for c in s["claims"]]
        return "\n".join(lines)


def _read_only(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


@dataclass(frozen=True)
class Picture:
    """A matplotlib figure that shows itself inline (PNG) in a notebook."""

    figure: Any  #: the matplotlib Figure (save it with `.figure.savefig(path)`)

    def _repr_png_(self) -> bytes:
        from app.figures import figure_png

        return figure_png(self.figure)

    def __repr__(self) -> str:
        width, height = self.figure.get_size_inches() * self.figure.dpi
        return f"mm-lab figure ({width:.0f} x {height:.0f} px): .figure.savefig(path) saves it"


@dataclass(frozen=True)
class LiveView:
    """The live app in an output cell: an iframe on `url` (through Jupyter's proxy when there is one)."""

    url: str
    height: int = VIEW_HEIGHT

    def _repr_html_(self) -> str:
        src = html.escape(self.url, quote=True)
        return (
            f'<iframe src="{src}" title="mm-lab live app" width="100%" height="{int(self.height)}" '
            'style="border: 1px solid #ccc; border-radius: 4px" allow="clipboard-write; fullscreen"></iframe>'
        )

    def __repr__(self) -> str:
        return f"mm-lab live app: {self.url}"


@dataclass(frozen=True)
class Grade:
    """An exercise's grade: one Result per criterion; shown as `mm-lab grade`'s table."""

    lesson: int
    title: str
    results: tuple[Result, ...]

    @property
    def score(self) -> float:
        """Points scored."""
        return sum(r.score for r in self.results)

    @property
    def max_score(self) -> float:
        """Full marks."""
        return sum(r.max_score for r in self.results)

    @property
    def full_marks(self) -> bool:
        """Whether every criterion scored all its points."""
        return all(r.score == r.max_score for r in self.results)

    def __repr__(self) -> str:
        return f"Lesson {self.lesson} exercise: {self.title}\n{table(self.results)}"


def _find_lesson(name: int | str) -> Lesson:
    from app.cli.serve import resolve_lesson

    slug = resolve_lesson(str(name))
    return next(lesson for lesson in discover_lessons() if lesson.slug == slug)


class Lab:
    """mm-lab in a notebook: one scenario, run headless (`run`), live (`show`), graded (`grade`).

    :param lesson: a lesson's number or slug: its scenario (no other settings with it, as `serve --lesson`).
    :param controller: a built-in's name, a controller file's path, or `control` defined in a cell
        (its cell is the controller file: `n_states`, `name`, `initial_state` beside it).
    :param settings: the scenario's settings by name, as `mm-lab run`'s flags (`duration=10`, `K=(100,)`).
    """

    def __init__(
        self, lesson: int | str | None = None, controller: str | Callable[..., Any] | None = None, **settings: Any
    ) -> None:
        from app.cli.scenario_options import scenario_from_settings

        self._cell: CellController | None = None
        self._file: ControllerFile | None = None
        self._live = Live()  #: the live app and the IPython hook: stopped by close(), or once the Lab is dropped
        self._robot: RobotModel | None = None
        self.last: Run | None = None  #: the last headless run
        self.lesson = _find_lesson(lesson) if lesson is not None else None
        if self.lesson is not None and settings:
            raise MMLabError(
                f"lesson= loads the lesson's own scenario, so {', '.join(sorted(settings))} would be ignored; "
                "drop lesson= or those settings"
            )
        if controller is not None:
            settings["controller"] = self._controller_value(controller)
        if self.lesson is None:
            self.scenario: Scenario = scenario_from_settings(settings)
        else:
            checked = scenario_from_settings({"controller": settings["controller"]}) if controller else None
            self.scenario = (
                self.lesson.scenario.replace(controller=checked.controller) if checked else self.lesson.scenario
            )
        if self._file is None and is_controller_file(self.scenario.controller):
            self._file = self._trust(Path(self.scenario.controller))
        # a cell run again makes a new Lab: the old one's server stops when nothing holds it (and at exit)
        self._finalizer = weakref.finalize(self, self._live.drop)

    # -- the controller ------------------------------------------------------------------------------
    def _controller_value(self, controller: str | Callable[..., Any]) -> str:
        """The scenario's controller for `controller=`: a name or path as given, a cell's function as its file."""
        if isinstance(controller, str):
            return controller
        if not callable(controller):
            raise MMLabError(f"controller= takes a name, a FILE.py or a function control(obs), got {controller!r}")
        path = is_file_function(controller)
        if path is None:
            self._live.folder = Path(tempfile.mkdtemp(prefix="mm-lab-notebook-"))
            self._cell = CellController(controller, self._live.folder, lambda value: isinstance(value, Lab))
            path = self._cell.path
            self._hook()
        self._file = self._trust(path)
        return str(path)

    @staticmethod
    def _trust(path: Path) -> ControllerFile:
        """Load the file in a supervised worker (the kernel's user named it); its load error if it does not load."""
        from app.cli.common import warn_if_compiling

        warn_if_compiling(controller_file=True)
        file = trust(path)
        file.loaded()  # ControllerFileError (one line: the file, the line, the error)
        return file

    def _hook(self) -> None:
        """Swap the cell's controller in after every cell that re-defines it."""
        shell = ipython()
        if shell is not None and self._live.shell is None:
            me = weakref.ref(self)

            def after_cell(*_result: Any) -> None:
                lab = me()
                if lab is not None:
                    lab._after_cell()

            shell.events.register("post_run_cell", after_cell)
            self._live.shell, self._live.hook = shell, after_cell

    def _after_cell(self, *_result: Any) -> None:
        """After a cell: if it defined the controller anew, write it and re-load it (the live app restarts on it)."""
        if self._cell is None:
            return
        try:
            if not self._cell.update():
                return
        except CellError as exc:
            print(f"mm-lab: {self._cell.name} was not swapped in: {exc}", file=sys.stderr)
            return
        file = trust(self._cell.path)
        if file.error is not None:
            print(f"mm-lab: the new {self._cell.name} does not load: {file.error}", file=sys.stderr)
        else:
            where = "the live app restarts on it; " if self._live.app is not None else ""
            print(f"mm-lab: {file.name} swapped in ({where}the next run and grade use it)")

    def _sync(self) -> None:
        """Take a re-defined cell controller (outside IPython's hooks too) and the file's last save."""
        if self._cell is not None:
            self._cell.update()
        if self._file is not None:
            self._file = self._trust(self._file.path)

    # -- runs ----------------------------------------------------------------------------------------
    @property
    def robot(self) -> RobotModel:
        """The robot every run of this Lab simulates (the paper's, shipped)."""
        if self._robot is None:
            self._robot = load_robot()
        return self._robot

    def run(self, duration: float | None = None) -> Run:
        """Run the scenario headless for `duration` [s] (default the scenario's) and return the Run."""
        from app.cli.common import warn_if_compiling
        from app.sim.simulation import Simulation

        self._sync()
        scenario = self.scenario if duration is None else self.scenario.replace(duration=float(duration))
        warn_if_compiling(controller_file=self._file is not None)
        sim = Simulation(scenario, self.robot, controller=self._file)
        try:
            self.last = Run.of(sim.run())
        finally:
            sim.close()
        return self.last

    def figure(self, run: Run | None = None) -> Picture:
        """The paper-style figure of `run` (default: the last run; none yet: run the scenario first)."""
        from app.figures import figure_for_recording

        run = run or self.last or self.run()
        return Picture(figure_for_recording(run.recording))

    def show(self, height: int = VIEW_HEIGHT, proxy: bool | None = None) -> LiveView:
        """The live app in the output cell; its server starts once per Lab, in a thread of the kernel.

        :param height: the iframe's height [CSS px].
        :param proxy: open it through Jupyter's proxy (`.../proxy/PORT/index.html`); None: when the
            kernel runs under a Jupyter server with jupyter-server-proxy (JupyterLab, JupyterHub,
            Binder), else at http://127.0.0.1:PORT/.
        """
        if self._live.app is None:
            self._sync()
            self._live.app = self._start_app()
        base = jupyter_base_url() if proxy is not False else None
        if proxy is None and base is not None and not proxy_available():
            print("mm-lab: jupyter-server-proxy is not installed: opening the app at 127.0.0.1", file=sys.stderr)
            base = None
        if proxy is True and base is None:
            base = "/"
        return LiveView(app_url(self._live.app.port, base), height)

    def _start_app(self) -> Any:
        from app.sim.simulation import warm_up
        from app.ui.server import AppServer

        warm_up(self.robot)
        lesson = self.lesson.slug if self.lesson is not None and self.scenario == self.lesson.scenario else None
        app = AppServer(self.scenario, host="127.0.0.1", port=0, robot=self.robot, lesson=lesson)
        with no_viser_banner():
            return app.start()

    def grade(self, lesson: int | str) -> Grade:
        """Grade the controller on a lesson's exercise, as `mm-lab grade FILE --lesson N`; shows the table."""
        self._sync()
        if self._file is None:
            raise MMLabError("grade() grades your controller: make the Lab with controller=control (or a FILE.py)")
        exercise = find_exercise(str(lesson))
        return Grade(exercise.lesson, exercise.title, tuple(grade(exercise, self._file.path)))

    def close(self) -> None:
        """Stop the live app (its server and simulations); runs and grades still work after it."""
        self._live.close()

    def __enter__(self) -> Lab:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
