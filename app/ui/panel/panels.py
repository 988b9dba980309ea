"""The control panel: Run, Controller, Force, Plant (and Lessons) tabs under a status line.

All handles live in one `Panels` dataclass made by `build_panels`. Callbacks only call Commands
(set targets and flags); `show` writes a scenario into the widgets without echoing it back.

Values arrive from the browser unchecked (viser casts the type, nothing else; a hand-made
websocket message can carry any number), so every callback first passes `Bounds`: numbers are
clamped to the widget's range (the clamped value is written back), non-finite numbers and unknown
dropdown options are refused and the widget restored. A `Gate` (presenter mode) refuses every
setting from a browser that has not been unlocked.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, fields
from typing import Any

import viser

from app.control.controllers import sensor_note
from app.control.gains import Gains
from app.sim.scenario import Scenario
from app.sim.settings import Setting, setting
from app.ui.page.page import page_extras
from app.ui.panel.panel_text import COMPARE_OFF, SCENE_LEGEND
from app.ui.panel.setting_widgets import SettingWidget, add_tab_settings
from app.ui.panel.sweep_tab import add_sweep_tab
from app.ui.run.commands import Commands
from app.ui.run.controller_choices import ControllerChoices, refresh
from app.ui.widgets import OPEN, Bounds, Echo, Gate, LogSlider, guarded, set_value

__all__ = ["OPEN", "Gate", "LogSlider", "Panels", "build_panels", "guarded", "set_value"]

#: The section 5 gains the "paper defaults" button restores.
PAPER = Scenario()


@dataclass
class Panels:
    """Every widget handle of the control panel."""

    status: viser.GuiMarkdownHandle
    reset_now: viser.GuiButtonHandle  #: the Reset button shown under the status line after a stop
    tabs: viser.GuiTabGroupHandle
    # Run
    play: viser.GuiButtonHandle
    step: viser.GuiButtonHandle
    reset: viser.GuiButtonHandle
    speed: viser.GuiSliderHandle[float]
    sim_time: viser.GuiNumberHandle[float]
    rtf: viser.GuiNumberHandle[float]
    trajectory: viser.GuiDropdownHandle[str]
    follow: viser.GuiCheckboxHandle
    trails: viser.GuiCheckboxHandle
    # Controller
    controller: viser.GuiDropdownHandle[str]
    controller_info: viser.GuiMarkdownHandle
    compare: viser.GuiDropdownHandle[str]
    lam: LogSlider
    K: LogSlider
    Kf: LogSlider
    Ku: LogSlider
    paper_gains: viser.GuiButtonHandle
    # Force
    force: viser.GuiDropdownHandle[str]
    force_x: viser.GuiSliderHandle[float]
    force_y: viser.GuiSliderHandle[float]
    force_period: viser.GuiSliderHandle[float]
    k_s: LogSlider
    F_max: viser.GuiSliderHandle[float]
    # Plant
    payload: viser.GuiSliderHandle[float]
    param_scale: viser.GuiSliderHandle[float]
    sensor_noise: viser.GuiSliderHandle[float]
    bias_x: viser.GuiSliderHandle[float]
    bias_y: viser.GuiSliderHandle[float]
    lessons_tab: viser.GuiTabHandle
    run_tab: viser.GuiTabHandle  #: for what a seat adds to the Run tab (the timeline, the chart downloads)
    # Export (Run tab)
    download_csv: viser.GuiButtonHandle
    download_png: viser.GuiButtonHandle
    download_page: viser.GuiButtonHandle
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

    @contextmanager
    def muted(self) -> Iterator[None]:
        """Widget writes inside this block are not sent back to the simulation."""
        previous = self.echo.muted
        self.echo.muted = True
        try:
            yield
        finally:
            self.echo.muted = previous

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


def build_panels(gui: viser.GuiApi, commands: Commands, gate: Gate = OPEN) -> Panels:
    """Create the control panel in `gui` (the server's: shared; a client's: its own) and wire it to `commands`."""
    echo = Echo()
    bounds = Bounds(echo)

    status = gui.add_markdown("**mm-lab** · starting…")
    reset_now = gui.add_button("Reset", color="red", visible=False, hint="Back to t = 0 with the same settings")
    tabs = gui.add_tab_group()

    run = tabs.add_tab("Run")
    with run:
        run_tab = _run_tab(gui, commands, bounds)
    with tabs.add_tab("Controller"):
        controller_tab = _controller_tab(gui, commands, bounds)
    with tabs.add_tab("Force"):
        force_tab = _force_tab(gui, commands, bounds)
    with tabs.add_tab("Plant"):
        plant_tab = _plant_tab(gui, commands, bounds)
    lessons_tab = tabs.add_tab("Lessons")
    sweep_controls = add_sweep_tab(tabs, gui, commands, gate)

    tab_widgets = [t.pop("settings") for t in (run_tab, controller_tab, force_tab, plant_tab)]
    # A setting declared later has no named field: it lives in `settings` only.
    named = {f.name for f in fields(Panels)}
    run_tab, controller_tab, force_tab, plant_tab = (
        {k: v for k, v in t.items() if k in named} for t in (run_tab, controller_tab, force_tab, plant_tab)
    )
    panels = Panels(
        status=status,
        reset_now=reset_now,
        tabs=tabs,
        **run_tab,
        **controller_tab,
        **force_tab,
        **plant_tab,
        settings={name: w for widgets in tab_widgets for name, w in widgets.items()},
        lessons_tab=lessons_tab,
        run_tab=run,
        echo=echo,
        bounds=bounds,
        gate=gate,
        choices=commands.choices,
    )
    _limit(panels)
    panels.controls = _lockable(panels) + sweep_controls
    speed = panels.settings["speed"].inputs
    panels.playback = [panels.reset_now, panels.play, panels.step, panels.reset, panels.trails, *speed]
    gui.add_html(page_extras(css=[css for w in panels.settings.values() for css in w.css]))
    _wire(panels, commands)
    return panels


def _run_tab(gui: viser.GuiApi, commands: Commands, bounds: Bounds) -> dict[str, Any]:
    """The Run tab: play, step, reset, speed, readouts, trajectory, view options, downloads."""
    play = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE, hint="Pause or resume the simulation")
    step = gui.add_button("Step 0.1 s", icon=viser.Icon.PLAYER_TRACK_NEXT, hint="Pause and advance 0.1 s")
    reset = gui.add_button("Reset", icon=viser.Icon.REFRESH, hint="Back to t = 0 with the same settings")
    value = _setting_values(commands)
    speed = SettingWidget(gui, setting("speed"), value(setting("speed")), bounds)
    sim_time = gui.add_number("sim time [s]", 0.0, step=0.01, disabled=True)
    rtf = gui.add_number("real-time ×", 0.0, step=0.01, disabled=True, hint="Measured simulated s per wall s")
    trajectory = SettingWidget(gui, setting("trajectory"), value(setting("trajectory")), bounds)
    follow = gui.add_checkbox("follow robot", True, hint="Keep the camera on the platform")
    trails = gui.add_checkbox("paths & trails", True, hint="Desired paths (light) and last 10 s (dark)")
    gui.add_markdown(SCENE_LEGEND)
    download_csv = gui.add_button(
        "Download CSV",
        icon=viser.Icon.FILE_DOWNLOAD,
        hint="Every signal of the last 60 s, the columns of `mm-lab run --out`, with the scenario: "
        "`mm-lab run --from FILE` replays it",
    )
    download_page = gui.add_button(
        "Download page",
        icon=viser.Icon.WORLD_WWW,
        hint="The same rows as one HTML page that plays offline (3D replay, charts, scenario): `mm-lab publish`",
    )
    download_png = gui.add_button(
        "Download figure",
        icon=viser.Icon.PHOTO,
        hint="This run drawn like the paper's figures (PNG); with a twin, the two side by side like Fig. 3",
    )
    return {
        "play": play,
        "step": step,
        "reset": reset,
        "speed": speed.handles[0],
        "sim_time": sim_time,
        "rtf": rtf,
        "trajectory": trajectory.handles[0],
        "settings": {"speed": speed, "trajectory": trajectory},
        "follow": follow,
        "trails": trails,
        "download_csv": download_csv,
        "download_png": download_png,
        "download_page": download_page,
    }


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
    widgets = {"controller": controller, **gains}
    return {
        "controller": controller.handles[0],
        "controller_info": controller_info,
        "compare": compare,
        **{name: w.handles[0] for name, w in gains.items()},
        "paper_gains": paper_gains,
        "settings": widgets,
    }


def _force_tab(gui: viser.GuiApi, commands: Commands, bounds: Bounds) -> dict[str, Any]:
    """The Force tab: the force profile, its amplitude and period, the drag spring."""

    def drag_help() -> None:
        gui.add_markdown(
            "**drag**: press on the magenta ball around the end-effector and pull; a spring F = k_s (pointer − "
            "grab point), in the floor plane, at most F_max, pulls it, in place of the force profile. "
            "Release: F = 0.  \n"
            "Arrows: **red** true F, **blue** estimate F̂; 10 cm = 10 N."
        )

    widgets = add_tab_settings(gui, "Force", _setting_values(commands), bounds, before={"drag_stiffness": drag_help})
    handles = {name: w.handles[0] for name, w in widgets.items()}
    return {
        **{k: v for k, v in handles.items() if k not in ("drag_stiffness", "drag_max")},
        "k_s": handles["drag_stiffness"],
        "F_max": handles["drag_max"],
        "settings": widgets,
    }


def _plant_tab(gui: viser.GuiApi, commands: Commands, bounds: Bounds) -> dict[str, Any]:
    """The Plant tab: how the real robot differs from the controller's model, and the force sensor."""
    gui.add_markdown("The real robot differs from the controller's model; **the controller is not told**.")
    widgets = add_tab_settings(gui, "Plant", _setting_values(commands), bounds)
    gui.add_markdown(
        "payload: point mass at the end-effector · mass ×: every mass and inertia · "
        "sensor σ and bias: noise and offset of the force sensor; " + sensor_note() + "."
    )
    bias_x, bias_y = widgets["sensor_bias"].handles
    return {
        **{name: w.handles[0] for name, w in widgets.items() if name != "sensor_bias"},
        "bias_x": bias_x,
        "bias_y": bias_y,
        "settings": widgets,
    }


def _limit(p: Panels) -> None:
    """What the inputs that are not declared settings may hold (the settings' own come with their widgets)."""
    p.bounds.choice(p.compare, (COMPARE_OFF, *p.choices.labels()))


def _lockable(p: Panels) -> list[Any]:
    """Every input a locked panel disables (view options and downloads stay enabled)."""
    inputs = [i for w in p.settings.values() for i in w.inputs]
    return [p.reset_now, p.play, p.step, p.reset, p.trails, p.compare, p.paper_gains, *inputs]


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
    "drag_stiffness": lambda p, c, v: c.set_spring(p.k_s.value, float(p.F_max.value)),
    "drag_max": lambda p, c, v: c.set_spring(p.k_s.value, float(p.F_max.value)),
}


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
