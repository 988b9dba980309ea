"""The control panel: Run, Controller, Force, Plant, Lessons and Sweep tabs under a status line.

All handles live in one `Panels` dataclass made by `build_panels`: the Run tab's from
`app.ui.panel.run_tab`, every declared setting's widgets from app.sim.settings' registry only
(`Panels.settings`, by field name; nothing names one by hand). Callbacks only call Commands
(set targets and flags); `show` writes a scenario into the widgets without echoing it back.

Values arrive from the browser unchecked (viser casts the type, nothing else; a hand-made
websocket message can carry any number), so every callback first passes `Bounds`: numbers are
clamped to the widget's range (the clamped value is written back), non-finite numbers and unknown
dropdown options are refused and the widget restored. A `Gate` (presenter mode) refuses every
setting from a browser that has not been unlocked.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from typing import Any

import viser

from app.control.controllers import sensor_note
from app.control.gains import Gains
from app.lesson import Lesson
from app.sim.scenario import Scenario
from app.sim.settings import Setting, setting
from app.ui.lessons.lessons_view import LessonsView
from app.ui.lessons.reading import ReadingView
from app.ui.page.page import page_extras
from app.ui.panel.chart_export import ChartDownload
from app.ui.panel.link_panel import LinkDesk
from app.ui.panel.panel_text import COMPARE_OFF
from app.ui.panel.replay_panel import ReplayControls
from app.ui.panel.run_tab import run_controls, run_playback, run_tab
from app.ui.panel.setting_widgets import SettingWidget, add_tab_settings
from app.ui.panel.sweep_tab import add_sweep_tab
from app.ui.panel.timeline_panel import TimelineControls
from app.ui.run.commands import Commands
from app.ui.run.controller_choices import ControllerChoices, refresh
from app.ui.widgets import OPEN, Bounds, Echo, Gate, Inputs, LogSlider, guarded, set_value

__all__ = ["OPEN", "Gate", "LogSlider", "Panels", "build_panels", "guarded", "set_value"]

#: The section 5 gains the "paper defaults" button restores.
PAPER = Scenario()


@dataclass
class Panels:
    """Every widget handle of the control panel; a declared setting's widgets only in `settings`.

    `panels.Kf`, `panels.force`: a declared setting's (first) widget by its field name, from `settings`.
    """

    status: viser.GuiMarkdownHandle
    reset_now: viser.GuiButtonHandle  #: the Reset button shown under the status line after a stop
    replay: ReplayControls | None  #: the replay box under the status line (a live session's panel has none)
    tabs: viser.GuiTabGroupHandle
    # Run (app.ui.panel.run_tab)
    run_tab: viser.GuiTabHandle
    play: viser.GuiButtonHandle
    step: viser.GuiButtonHandle
    reset: viser.GuiButtonHandle
    timeline: TimelineControls
    sim_time: viser.GuiNumberHandle[float]
    rtf: viser.GuiNumberHandle[float]
    follow: viser.GuiCheckboxHandle
    trails: viser.GuiCheckboxHandle
    present: viser.GuiButtonHandle  #: presentation mode (the key p)
    shortcuts: viser.GuiButtonHandle  #: the keys' overlay (the key ?)
    download_csv: viser.GuiButtonHandle
    download_page: viser.GuiButtonHandle
    download_png: viser.GuiButtonHandle
    charts: ChartDownload
    links: LinkDesk
    # Controller
    controller_info: viser.GuiMarkdownHandle
    compare: viser.GuiDropdownHandle[str]
    paper_gains: viser.GuiButtonHandle
    # Lessons
    lessons_tab: viser.GuiTabHandle
    lessons: LessonsView
    reading: ReadingView
    echo: Echo
    bounds: Bounds
    gate: Gate = OPEN
    settings: dict[str, SettingWidget] = field(default_factory=dict)  #: every declared setting's widget
    controls: list[Any] = field(default_factory=list)  #: every input a locked panel disables
    #: the inputs of `controls` a replay keeps (play, step, reset, speed, trails, the timeline): the rest is read only
    playback: list[Any] = field(default_factory=list)
    locked: bool = False  #: settings disabled (presenter mode's viewers)
    read_only: bool = False  #: a replay: every input but `playback` disabled
    stopped: bool = False  #: the run stopped (Play and Step disabled, one Reset)
    choices: ControllerChoices = field(default_factory=ControllerChoices)  #: built-ins + controller files

    def __getattr__(self, name: str) -> Any:
        """A declared setting's first widget by its field name (`settings` holds them all)."""
        widgets = self.__dict__.get("settings", {})
        if name in widgets:
            return widgets[name].handles[0]
        raise AttributeError(f"{type(self).__name__!r} has no widget or setting {name!r}")

    def muted(self) -> AbstractContextManager[None]:
        """Widget writes inside this block are not sent back to the simulation."""
        return self.echo.mute()

    def set_locked(self, locked: bool) -> None:
        """Disable (True) or enable every setting; view options and downloads stay enabled."""
        self.locked = locked
        self._disable()

    def set_read_only(self, read_only: bool) -> None:
        """A replay (True): disable every setting but the playback inputs; False: a live run again."""
        if read_only != self.read_only:
            self.read_only = read_only
            self._disable()

    def _disable(self) -> None:
        keep = {id(handle) for handle in self.playback}
        for handle in self.controls:
            off = self.locked or (self.read_only and id(handle) not in keep)
            if handle.disabled != off:
                handle.disabled = off
        self.show_stopped(self.stopped)

    def show_stopped(self, stopped: bool) -> None:
        """After a stop Play and Step do nothing: disabled; one Reset (the red one under the status line)."""
        self.stopped = stopped
        if self.reset_now.visible != stopped:
            self.reset_now.visible = stopped
        if self.reset.visible == stopped:
            self.reset.visible = not stopped
        for handle in (self.play, self.step):
            if handle.disabled != (stopped or self.locked):
                handle.disabled = stopped or self.locked

    def show_run(self, speed: float, k_s: float, F_max: float) -> None:
        """Write the speed and the drag spring into the widgets."""
        with self.muted():
            for name, value in (("speed", speed), ("drag_stiffness", k_s), ("drag_max", F_max)):
                self.settings[name].show(value)

    def show_compare(self, controller: str | None) -> None:
        """Write the comparison twin's controller (or off) into its dropdown."""
        with self.muted():
            refresh(self.compare, (COMPARE_OFF, *self.choices.labels()), self.bounds)
            set_value(self.compare, COMPARE_OFF if controller is None else self.choices.label(controller))
        self.bounds.remember(self.compare)

    def show(self, sc: Scenario) -> None:
        """Write a scenario into the widgets (lesson load, paper defaults)."""
        with self.muted():
            refresh(self.controller, self.choices.labels(), self.bounds)  # a file's name may have changed
            for name, widget in self.settings.items():
                if widget.setting.scope == "scenario":
                    widget.show(self.choices.label(sc.controller) if name == "controller" else getattr(sc, name))
            self.controller_info.content = self.choices.markdown(sc.controller)


def build_panels(
    gui: viser.GuiApi,
    commands: Commands,
    gate: Gate = OPEN,
    lessons: Sequence[Lesson] = (),
    notify: Callable[[str, bool], None] | None = None,
    after: Callable[[], None] | None = None,
) -> Panels:
    """Create the control panel in `gui` (the server's: shared; a client's: its own) and wire it to `commands`.

    `notify` (a notice for this panel's seat; default: the session's) and `after` (show the settings
    now) are what a page's link reports to and does once it changed settings (app.ui.panel.link_panel).
    """
    echo = Echo()
    inputs = Inputs(echo, Bounds(echo), gate)
    value = _setting_values(commands)
    status = gui.add_markdown("**mm-lab** · starting…")
    reset_now = gui.add_button("Reset", color="red", visible=False, hint="Back to t = 0 with the same settings")
    replay = ReplayControls(gui, inputs, commands) if commands.replay is not None else None
    tabs = gui.add_tab_group()
    run, controller_tab, force_tab, plant_tab, lessons_tab = (
        tabs.add_tab(name) for name in ("Run", "Controller", "Force", "Plant", "Lessons")
    )
    with controller_tab:
        controller = _controller_tab(gui, commands, inputs.bounds)
    with force_tab:
        force = _force_tab(gui, value, inputs.bounds)
    with plant_tab:
        plant = _plant_tab(gui, value, inputs.bounds)
    with lessons_tab:
        lessons_view = LessonsView(gui, lessons, commands, gate)
        reading = ReadingView(gui, after=getattr(lessons_view, "next", None))
    with run:
        run_fields = run_tab(gui, inputs, commands, value, lessons_view, notify or commands.notify, after or _no_op)
    sweep_controls = add_sweep_tab(tabs, gui, commands, gate)
    widgets = {**run_fields["settings"], **controller.pop("settings"), **force, **plant}
    panels = Panels(
        status=status,
        reset_now=reset_now,
        replay=replay,
        tabs=tabs,
        run_tab=run,
        **{k: v for k, v in run_fields.items() if k != "settings"},
        **controller,
        lessons_tab=lessons_tab,
        lessons=lessons_view,
        reading=reading,
        echo=echo,
        bounds=inputs.bounds,
        gate=gate,
        settings=widgets,
        choices=commands.choices,
    )
    _limit(panels)
    replay_inputs = replay.controls if replay is not None else []
    panels.controls = [*_lockable(panels), *run_controls(run_fields), *sweep_controls, *lessons_view.controls]
    panels.controls += replay_inputs
    panels.playback = [panels.reset_now, *run_playback(run_fields), *replay_inputs]
    gui.add_html(page_extras(css=[css for w in panels.settings.values() for css in w.css]))
    _wire(panels, commands)
    return panels


def _no_op() -> None:
    """A page's link changed nothing this panel shows by itself."""


def _setting_values(commands: Commands) -> Callable[[Setting], Any]:
    """A setting's current value: the scenario's field, or a live knob of the app."""
    sc, spring = commands.scenario, commands.spring
    live = {"speed": commands.speed, "drag_stiffness": spring.k_s, "drag_max": spring.F_max}
    return lambda s: live[s.field] if s.scope == "live" else getattr(sc, s.field)


def _controller_tab(gui: viser.GuiApi, commands: Commands, bounds: Bounds) -> dict[str, Any]:
    """The Controller tab: the controller, its comparison twin and the gains (Eqs. (24)-(26), (34), (45))."""
    value, choices, sc = _setting_values(commands), commands.choices, commands.scenario
    controller = SettingWidget(gui, setting("controller"), choices.label(sc.controller), bounds, choices.labels())
    controller_info = gui.add_markdown(choices.markdown(sc.controller))
    compare = gui.add_dropdown(
        "compare with",
        (COMPARE_OFF, *choices.labels()),
        initial_value=COMPARE_OFF if commands.compare is None else choices.label(commands.compare),
        hint="A translucent orange twin runs the same scenario and force under this controller "
        "(the plots get a chart of both errors); choosing restarts both at t = 0",
    )
    gains = add_tab_settings(gui, "Controller", value, bounds, skip=("controller",))
    paper = ", ".join(f"{setting(n).label}={getattr(PAPER, n)[0]:g}" for n in Gains._fields)
    paper_gains = gui.add_button("Paper defaults", icon=viser.Icon.RESTORE, hint=paper)
    return {
        "controller_info": controller_info,
        "compare": compare,
        "paper_gains": paper_gains,
        "settings": {"controller": controller, **gains},
    }


def _force_tab(gui: viser.GuiApi, value: Callable[[Setting], Any], bounds: Bounds) -> dict[str, SettingWidget]:
    """The Force tab: the force profile, its amplitude and period, the drag spring."""

    def drag_help() -> None:
        gui.add_markdown(
            "**drag**: press on the magenta ball around the end-effector and pull; a spring F = k_s (pointer − "
            "grab point), in the floor plane, at most F_max, pulls it, in place of the force profile. "
            "Release: F = 0.  \n"
            "Arrows: **red** true F, **blue** estimate F̂; 10 cm = 10 N."
        )

    return add_tab_settings(gui, "Force", value, bounds, before={"drag_stiffness": drag_help})


def _plant_tab(gui: viser.GuiApi, value: Callable[[Setting], Any], bounds: Bounds) -> dict[str, SettingWidget]:
    """The Plant tab: how the real robot differs from the controller's model, and the force sensor."""
    gui.add_markdown("The real robot differs from the controller's model; **the controller is not told**.")
    widgets = add_tab_settings(gui, "Plant", value, bounds)
    gui.add_markdown(
        "payload: point mass at the end-effector · mass ×: every mass and inertia · "
        "sensor σ and bias: noise and offset of the force sensor; " + sensor_note() + "."
    )
    return widgets


def _limit(p: Panels) -> None:
    """What the inputs that are not declared settings may hold (the settings' own come with their widgets)."""
    p.bounds.choice(p.compare, (COMPARE_OFF, *p.choices.labels()))


def _lockable(p: Panels) -> list[Any]:
    """Every input a locked panel disables but the Run tab's and the other tabs' own (view options and
    downloads stay enabled)."""
    inputs = [i for w in p.settings.values() for i in w.inputs]
    return [p.reset_now, p.compare, p.paper_gains, *inputs]


def _wire(p: Panels, commands: Commands) -> None:
    """Callbacks: each one sets a target or posts a command, nothing slow."""

    def live(fn: Callable[..., object]) -> Callable[..., None]:
        return guarded(p, commands, fn)

    def accept_log(handle: Any) -> bool:
        """LogSlider pre-check: the gate and the range (its callback receives the value, not the event)."""
        if p.echo.muted:
            return False
        if not p.gate.allowed():
            p.gate.refused()
            return False
        if not p.bounds.accept(handle):
            commands.notify(f"refused a value outside what {handle.label!r} offers")
            return False
        return True

    def on_play(_: Any) -> None:
        commands.set_paused(not commands.runner.paused)

    for button in (p.reset, p.reset_now):
        button.on_click(live(lambda _: commands.reset()))
    p.play.on_click(live(on_play))
    p.step.on_click(live(lambda event: commands.step(0.1, event.client)))  # the browser pays (app.ui.run.fair_share)
    p.compare.on_update(
        live(
            lambda _: commands.set_compare(None if p.compare.value == COMPARE_OFF else p.choices.value(p.compare.value))
        )
    )

    def on_paper(_: Any) -> None:
        sc = commands.change(**{n: getattr(PAPER, n) for n in Gains._fields})
        p.show(sc)

    p.paper_gains.on_click(live(on_paper))
    for name, widget in p.settings.items():
        widget.on_change(commands.guard(_apply(p, commands, name)), accept_log, commands.notify)


#: What a change of a live knob (a Setting with scope "live") does; scenario settings change the scenario.
LIVE_KNOBS: dict[str, Callable[[Panels, Commands, Any], object]] = {
    "speed": lambda p, c, v: c.set_speed(float(v)),
    "drag_stiffness": lambda p, c, v: c.set_spring(*_spring(p)),
    "drag_max": lambda p, c, v: c.set_spring(*_spring(p)),
}


def _spring(p: Panels) -> tuple[float, float]:
    """The drag spring's k_s and F_max as the Force tab's widgets hold them."""
    return p.settings["drag_stiffness"].read(), p.settings["drag_max"].read()


def _apply(p: Panels, commands: Commands, name: str) -> Callable[[Any], object]:
    """The callback of one setting's widget: the scenario field changes, or its live knob acts."""
    if name in LIVE_KNOBS:
        return lambda value: LIVE_KNOBS[name](p, commands, value)

    def change(value: Any) -> object:
        if name == "controller":
            value = p.choices.value(value)  # a label -> a built-in or a trusted file, never a path sent
            p.controller_info.content = p.choices.markdown(value)
        return commands.change(**{name: value})

    return change
