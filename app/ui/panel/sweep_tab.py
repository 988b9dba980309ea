"""The Sweep tab: choose two settings and a metric, run the map in the background, load a cell live.

The sweep itself is the simulation's `SweepDesk` (app.ui.run.sweep_desk): every panel on the same
simulation shows the same progress and map. Choosing the axes is this panel's own business; starting,
stopping and loading a cell pass the panel's `Gate` (presenter mode: the unlocked teacher only).
viser's images have no click events (1.1.1: `GuiImageHandle` has no on_click, its client
component only offers "expand"), so a cell is picked from a list under the map.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
import viser

from app.errors import ConfigError
from app.sim.settings import Setting
from app.ui.literal import literal
from app.ui.run.commands import Commands
from app.ui.run.sweep_desk import (
    AXIS_SETTINGS,
    DURATION_RANGE,
    MAP_METRICS,
    MAX_RUNS,
    POINTS_RANGE,
    SweepAxis,
    SweepDesk,
    axis_setting,
    make_axis,
)
from app.ui.run.sweep_desk import Cell as Cell
from app.ui.widgets import set_value

#: The axes a new tab proposes: the docs' gain map for Theorem 2 (docs/sweeps.md), 5 × 5 (25 runs of 10 s).
DEFAULT_AXES = (("K", 20.0, 500.0, 5), ("K_f", 1e-4, 1e-2, 5))
NO_CELL = "(no map yet)"
INTRO = (
    "Map two settings over a grid of short headless runs of the live scenario, in a background "
    f"process: the live simulation keeps running. At most {MAX_RUNS} runs."
)


class GateLike(Protocol):
    """app.ui.panel.panels.Gate: who may start a sweep or load a cell from this panel."""

    @property
    def allowed(self) -> Callable[[], bool]: ...

    @property
    def refused(self) -> Callable[[], None]: ...


def _number(text: Any, what: str) -> float:
    try:
        value = float(str(text).strip())
    except ValueError:
        raise ConfigError(f"{what}: {str(text)[:20]!r} is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(f"{what} must be finite")
    return value


class AxisInputs:
    """One axis' widgets: which setting, from, to, points, log."""

    def __init__(self, gui: viser.GuiApi, axis: str, label: str, lo: float, hi: float, points: int) -> None:
        labels = tuple(s.label for s in AXIS_SETTINGS)
        s = axis_setting(label)
        self.setting = gui.add_dropdown(f"{axis} axis", labels, initial_value=s.label, hint="A setting of the schema")
        self.lo = gui.add_text(f"{axis} from", f"{lo:g}", hint="First value (e.g. 1e-4)")
        self.hi = gui.add_text(f"{axis} to", f"{hi:g}", hint="Last value")
        self.points = gui.add_slider(f"{axis} points", *POINTS_RANGE, 1, points)
        self.log = gui.add_checkbox(f"{axis} log", s.log, hint="Values evenly spaced in log (gains)")
        self.name = axis

    @property
    def controls(self) -> list[Any]:
        return [self.setting, self.lo, self.hi, self.points, self.log]

    def choose(self, setting: Setting) -> None:
        """The setting's own range and scale from the schema."""
        lo, hi = setting.widget_range()
        if setting.lo_open and lo <= setting.lo:
            lo = hi / 100 if setting.log else lo + (hi - lo) / 10
        set_value(self.lo, f"{lo:g}")
        set_value(self.hi, f"{hi:g}")
        set_value(self.log, bool(setting.log))

    def axis(self) -> SweepAxis:
        """The axis these widgets describe (a ConfigError says what is wrong)."""
        setting = axis_setting(str(self.setting.value))
        points = self.points.value
        if isinstance(points, bool) or not isinstance(points, (int, float)) or not math.isfinite(points):
            raise ConfigError(f"{self.name} points must be a number")
        lo = _number(self.lo.value, f"{self.name} from")
        hi = _number(self.hi.value, f"{self.name} to")
        return make_axis(setting, lo, hi, int(points), bool(self.log.value))


class SweepTab:
    """The widgets of one panel's Sweep tab, on the simulation's SweepDesk."""

    def __init__(self, gui: viser.GuiApi, commands: Commands, gate: GateLike) -> None:
        self.commands = commands
        self.desk: SweepDesk = commands.sweeps
        self._gate = gate
        self._lock = threading.Lock()
        self._cells: dict[str, Cell] = {}
        self._version = -1
        self.controls: list[Any] = []
        if self.desk.disabled:
            gui.add_markdown(self.desk.disabled)
            return
        gui.add_markdown(INTRO)
        self.x = AxisInputs(gui, "x", *DEFAULT_AXES[0])
        self.y = AxisInputs(gui, "y", *DEFAULT_AXES[1])
        self.metric = gui.add_dropdown("metric", MAP_METRICS, initial_value="f_settle", hint="What the map shows")
        self.duration = gui.add_slider("run [s]", *DURATION_RANGE, 1.0, 10.0, hint="Simulated time of each run")
        self.count = gui.add_markdown("")
        self.start = gui.add_button("Start sweep", icon=viser.Icon.PLAYER_PLAY)
        self.stop = gui.add_button("Stop sweep", icon=viser.Icon.PLAYER_STOP, color="red", visible=False)
        self.progress = gui.add_progress_bar(0.0, animated=True, visible=False)
        self.message = gui.add_markdown("")
        self.image = gui.add_image(np.full((2, 2, 4), 255, dtype=np.uint8), visible=False, format="png")
        self.cell = gui.add_dropdown("cell", (NO_CELL,), hint="One run of the map: its settings and result")
        self.load = gui.add_button("Load this cell live", icon=viser.Icon.PLAYER_PLAY, disabled=False)
        self.twin = gui.add_button("Compare with this cell (twin)", icon=viser.Icon.COPY)
        self.controls = [*self.x.controls, *self.y.controls, self.metric, self.duration, self.start, self.stop]
        self.controls += [self.load, self.twin]
        self._wire()
        self.desk.add_view(self)
        self.sweep_changed(self.desk)

    def _wire(self) -> None:
        guard = self.commands.guard
        for inputs in (self.x, self.y):
            inputs.setting.on_update(guard(lambda _, a=inputs: self._chose(a)))
            for handle in (inputs.lo, inputs.hi, inputs.points, inputs.log):
                handle.on_update(guard(lambda _: self._count()))
        self.duration.on_update(guard(lambda _: self._count()))
        self.start.on_click(self._gated(self._start))
        self.stop.on_click(self._gated(lambda: self.desk.stop()))
        self.load.on_click(self._gated(self._load))
        self.twin.on_click(self._gated(self._compare))
        self._count()

    def _gated(self, fn: Callable[[], object]) -> Callable[[Any], None]:
        """A button that changes the shared simulation: the panel's gate first, errors as notices."""
        safe = self.commands.guard(fn)

        def call(_: Any) -> None:
            if self._gate.allowed():
                safe()
            else:
                self._gate.refused()

        return call

    def _chose(self, inputs: AxisInputs) -> None:
        if str(inputs.setting.value) not in {s.label for s in AXIS_SETTINGS}:
            set_value(inputs.setting, AXIS_SETTINGS[0].label)  # a forged option: back to a real one
        inputs.choose(axis_setting(str(inputs.setting.value)))
        self._count()

    def _count(self) -> None:
        """Say how many runs the axes make (or what is wrong with them) before anything starts."""
        try:
            runs = len(self.x.axis().values) * len(self.y.axis().values)
        except ConfigError as exc:
            self.count.content = f"⚠️ {literal(str(exc))}"  # it may echo what was typed
            return
        over = f" — more than {MAX_RUNS}: use fewer points" if runs > MAX_RUNS else ""
        self.count.content = f"{runs} runs of {float(self.duration.value):g} s{over}"

    def _start(self) -> None:
        metric = str(self.metric.value)
        duration = float(self.duration.value)
        if metric not in MAP_METRICS:
            raise ConfigError(f"unknown metric {metric!r}")
        if not math.isfinite(duration):
            raise ConfigError("the run duration must be finite")
        duration = min(max(duration, DURATION_RANGE[0]), DURATION_RANGE[1])
        runs = self.desk.start(self.commands.scenario, self.x.axis(), self.y.axis(), metric, duration)
        self.commands.notify(f"sweep started: {runs} runs in a background process", warning=False)

    def _chosen(self) -> Cell:
        cell = self._cells.get(str(self.cell.value))
        if cell is None:
            raise ConfigError("no cell chosen: run a sweep, then pick a cell from the list")
        return cell

    def _load(self) -> None:
        cell, base = self._chosen(), self.desk.base
        assert base is not None
        self.commands.load(base.replace(**cell.overrides))
        self.commands.notify(f"loaded the sweep cell {cell.label}; restarted at t = 0", warning=False)

    def _compare(self) -> None:
        cell = self._chosen()
        self.commands.set_compare(self.commands.scenario.controller, cell.overrides)
        self.commands.notify(f"twin: this scenario with the sweep cell {cell.label}", warning=False)

    # -- showing the desk (any thread) ------------------------------------------------------------
    def sweep_changed(self, desk: SweepDesk) -> None:
        """Progress, map and cells as the desk has them now."""
        with self._lock:
            if desk.version == self._version:
                return
            self._version = desk.version
            done, total = desk.progress()
            running = desk.running
            self.start.visible, self.stop.visible = not running, running
            self.progress.visible = running or total > 0
            set_value(self.progress, 100.0 * done / total if total else 0.0)
            self.progress.animated = running
            self.message.content = literal(desk.message)
            if running or desk.image is None:
                self.image.visible = False
                self._show_cells([])
                return
            self.image.image = desk.image
            self.image.visible = True
            self._show_cells(desk.cells)

    def _show_cells(self, cells: list[Cell]) -> None:
        self._cells = {c.label: c for c in cells}
        options = tuple(self._cells) or (NO_CELL,)
        if tuple(self.cell.options) != options:
            self.cell.options = options
            set_value(self.cell, options[0])


def add_sweep_tab(tabs: viser.GuiTabGroupHandle, gui: viser.GuiApi, commands: Commands, gate: GateLike) -> list[Any]:
    """The Sweep tab in `tabs`; returns the inputs a locked panel disables."""
    with tabs.add_tab("Sweep"):
        return SweepTab(gui, commands, gate).controls
