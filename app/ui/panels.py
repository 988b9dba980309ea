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

import math
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import viser

from app.control.controllers import CONTROLLERS
from app.control.references import TRAJECTORIES
from app.sim.forces import force_types
from app.sim.scenario import Scenario
from app.ui.commands import Commands
from app.ui.sim_thread import SPEED_RANGE

#: The section 5 gains the "paper defaults" button restores.
PAPER = Scenario()
#: Drag handle: spring stiffness range [N/m] and force cap range [N].
K_S_RANGE, F_MAX_RANGE = (20.0, 2000.0), (10.0, 300.0)

#: What the colours in the 3D view mean (shown under the Run tab).
SCENE_LEGEND = (
    '<span style="color:#dc2828">━━</span> true force F, '
    '<span style="color:#1e5adc">━━</span> estimate F̂ (arrows at the end-effector, 10 cm = 10 N)  \n'
    '<span style="color:#783caa">━━</span> end-effector, last 10 s · '
    '<span style="color:#c8aaeb">━━</span> its desired path  \n'
    '<span style="color:#3c3c3c">━━</span> platform point, last 10 s · '
    '<span style="color:#96bee1">━━</span> its desired path  \n'
    "Drag the gizmo at the end-effector to push it (Force tab: k_s, F_max); in presenter mode only the "
    "unlocked teacher has one."
)

_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


#: "compare with": no twin, or a twin under one of the four controllers.
COMPARE_OFF = "no twin"
COMPARE_CHOICES: tuple[str, ...] = (COMPARE_OFF, *CONTROLLERS)


#: Force sensor bias sliders [N].
BIAS_RANGE = (-20.0, 20.0)
#: Log-slider ranges wide enough for lesson 8's "too stiff for RK4" (K ≈ 1800 at dt = 1 ms) and K_f = 1e-7.
K_RANGE, KF_RANGE = (10.0, 1e4), (1e-8, 1e-1)


def _clip(value: float, bounds: tuple[float, float]) -> float:
    return float(min(max(value, bounds[0]), bounds[1]))


def _fmt(value: float) -> str:
    """Three significant digits, scientific below 0.01."""
    return f"{value:.2g}" if abs(value) < 0.01 else f"{value:.3g}"


def set_value(handle: Any, value: Any) -> None:
    """handle.value = value (viser's generic property setter confuses mypy)."""
    handle.value = value


class _Echo(threading.local):
    """Per-thread flag: widget writes made by `show` must not be sent back to the simulation."""

    muted = False


class Bounds:
    """What each input may hold: a numeric range or a set of options; the last accepted value."""

    def __init__(self, echo: _Echo) -> None:
        self._echo = echo
        self._rules: dict[int, tuple[float, float] | tuple[str, ...]] = {}
        self._good: dict[int, Any] = {}

    def range(self, handle: Any, lo: float, hi: float) -> Any:
        """`handle` holds a number in [lo, hi]."""
        self._rules[id(handle)] = (float(lo), float(hi))
        self._good[id(handle)] = handle.value
        return handle

    def choice(self, handle: Any, options: Sequence[str]) -> Any:
        """`handle` holds one of `options`."""
        self._rules[id(handle)] = tuple(str(o) for o in options)
        self._good[id(handle)] = handle.value
        return handle

    def accept(self, handle: Any) -> bool:
        """Check the value the browser sent: clamp it (True), or restore the last good one (False)."""
        rule = self._rules.get(id(handle))
        if rule is None:
            return True
        value = handle.value
        if rule and isinstance(rule[0], str):
            ok = isinstance(value, str) and value in rule
        else:
            lo, hi = float(rule[0]), float(rule[1])
            ok = isinstance(value, (int, float)) and math.isfinite(value)
            if ok and not lo <= value <= hi:
                self._write(handle, min(max(float(value), lo), hi))
        if not ok:
            self._write(handle, self._good[id(handle)])
            return False
        self._good[id(handle)] = handle.value
        return True

    def remember(self, handle: Any) -> None:
        """The server wrote this value itself: it is the one to restore."""
        if id(handle) in self._good:
            self._good[id(handle)] = handle.value

    def _write(self, handle: Any, value: Any) -> None:
        previous = self._echo.muted
        self._echo.muted = True
        try:
            set_value(handle, value)
        finally:
            self._echo.muted = previous


@dataclass(frozen=True)
class Gate:
    """Who may change settings from this panel: `allowed()`, else `refused()` is called instead."""

    allowed: Callable[[], bool]
    refused: Callable[[], None]


OPEN = Gate(lambda: True, lambda: None)


class LogSlider:
    """A slider over log10 of a positive setting; its label shows the value itself.

    The number box next to viser's slider shows the slider's own value, here log10 of the setting
    (the label and the hint say so); marks label the decades.
    """

    def __init__(
        self, gui: viser.GuiApi, name: str, lo: float, hi: float, value: float, hint: str, bounds: Bounds | None = None
    ) -> None:
        self.name = name
        self.lo, self.hi = lo, hi
        self.bounds = bounds
        e_lo, e_hi = math.log10(lo), math.log10(hi)
        decades = range(math.ceil(e_lo - 1e-9), math.floor(e_hi + 1e-9) + 1)
        # Past 5 decades every other one is labelled: the labels would overlap (K_f spans 7).
        every = 2 if len(decades) > 5 else 1
        marks = tuple(
            (float(d), f"10{str(d).translate(_SUPERSCRIPT)}") if (d - decades[0]) % every == 0 else float(d)
            for d in decades
        )
        self.handle = gui.add_slider(
            self._label(value),
            min=round(e_lo, 2),
            max=round(e_hi, 2),
            step=0.05,
            initial_value=self._exponent(value),
            marks=marks,
            hint=f"{hint} Log scale: the box shows log₁₀ {name}.",
        )
        if bounds is not None:
            bounds.range(self.handle, round(e_lo, 2), round(e_hi, 2))

    def _exponent(self, value: float) -> float:
        value = min(max(value, self.lo), self.hi)
        return round(math.log10(value), 2)

    def _label(self, value: float) -> str:
        return f"{self.name} = {_fmt(value)}"

    @property
    def value(self) -> float:
        """The setting (10 ** slider value)."""
        return float(10.0**self.handle.value)

    def set(self, value: float) -> None:
        """Move the slider to `value` (clipped to the range)."""
        set_value(self.handle, self._exponent(value))
        if self.bounds is not None:
            self.bounds.remember(self.handle)
        self.relabel()

    def relabel(self) -> None:
        """Show the current value in the label."""
        self.handle.label = self._label(self.value)

    def on_change(self, fn: Callable[[float], object], accept: Callable[[Any], bool] | None = None) -> None:
        """Call fn(value) when the user moves the slider (if `accept(handle)` passes)."""

        @self.handle.on_update
        def _(_: Any) -> None:
            if accept is not None and not accept(self.handle):
                return
            self.relabel()
            fn(self.value)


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
    run_tab: viser.GuiTabHandle
    # Export (Run tab)
    download_csv: viser.GuiButtonHandle
    download_png: viser.GuiButtonHandle
    download_page: viser.GuiButtonHandle
    echo: _Echo
    bounds: Bounds
    gate: Gate = OPEN
    controls: list[Any] = field(default_factory=list)  #: every input a locked panel disables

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
        for handle in self.controls:
            if handle.disabled != locked:
                handle.disabled = locked

    def show_run(self, speed: float, k_s: float, F_max: float) -> None:
        """Write the speed and the drag spring into the widgets."""
        with self.muted():
            set_value(self.speed, float(min(max(speed, SPEED_RANGE[0]), SPEED_RANGE[1])))
            self.k_s.set(k_s)
            set_value(self.F_max, float(min(max(F_max, F_MAX_RANGE[0]), F_MAX_RANGE[1])))
        for handle in (self.speed, self.F_max):
            self.bounds.remember(handle)

    def show_compare(self, controller: str | None) -> None:
        """Write the comparison twin's controller (or off) into its dropdown."""
        with self.muted():
            set_value(self.compare, controller or COMPARE_OFF)
        self.bounds.remember(self.compare)

    def show(self, sc: Scenario) -> None:
        """Write a scenario into the widgets (lesson load, paper defaults)."""
        with self.muted():
            set_value(self.trajectory, sc.trajectory)
            set_value(self.controller, sc.controller)
            self.controller_info.content = controller_markdown(sc.controller)
            self.lam.set(sc.lam[0])
            self.K.set(sc.K[0])
            self.Kf.set(sc.Kf[0])
            self.Ku.set(sc.Ku[0])
            set_value(self.force, sc.force)
            set_value(self.force_x, float(min(max(sc.force_x, -150.0), 150.0)))
            set_value(self.force_y, float(min(max(sc.force_y, -150.0), 150.0)))
            set_value(self.force_period, float(min(max(sc.force_period, 1.0), 30.0)))
            set_value(self.payload, float(min(sc.payload, 10.0)))
            set_value(self.param_scale, float(min(max(sc.param_scale, 0.25), 3.0)))
            set_value(self.sensor_noise, float(min(sc.sensor_noise, 20.0)))
            set_value(self.bias_x, _clip(sc.sensor_bias[0], BIAS_RANGE))
            set_value(self.bias_y, _clip(sc.sensor_bias[1], BIAS_RANGE))
        for handle in (
            self.trajectory,
            self.controller,
            self.force,
            self.force_x,
            self.force_y,
            self.force_period,
            self.payload,
            self.param_scale,
            self.sensor_noise,
            self.bias_x,
            self.bias_y,
        ):
            self.bounds.remember(handle)


def controller_markdown(name: str) -> str:
    """What the chosen controller knows and adapts."""
    spec = CONTROLLERS[name]
    force = {0: "F̂ = 0 (no compensation)", 1: "F̂ = force sensor reading", 2: "F̂ adapted, Eq. (34)/(44)"}
    psi = "Ψ̂ adapted, Eq. (45)" if spec.adapts_parameters else "Ψ = nominal URDF values"
    return f"**{spec.title}** — {spec.equations}  \n{force[int(spec.force_source)]}; {psi}"


def build_panels(gui: viser.GuiApi, commands: Commands, gate: Gate = OPEN) -> Panels:
    """Create the control panel in `gui` (the server's: shared; a client's: its own) and wire it to `commands`."""
    echo = _Echo()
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

    panels = Panels(
        status=status,
        reset_now=reset_now,
        tabs=tabs,
        **run_tab,
        **controller_tab,
        **force_tab,
        **plant_tab,
        lessons_tab=lessons_tab,
        run_tab=run,
        echo=echo,
        bounds=bounds,
        gate=gate,
    )
    _limit(panels)
    panels.controls = _lockable(panels)
    _wire(panels, commands)
    return panels


def _run_tab(gui: viser.GuiApi, commands: Commands, bounds: Bounds) -> dict[str, Any]:
    """The Run tab: play, step, reset, speed, readouts, trajectory, view options, downloads."""
    sc = commands.scenario
    play = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE, hint="Pause or resume the simulation")
    step = gui.add_button("Step 0.1 s", icon=viser.Icon.PLAYER_TRACK_NEXT, hint="Pause and advance 0.1 s")
    reset = gui.add_button("Reset", icon=viser.Icon.REFRESH, hint="Back to t = 0 with the same settings")
    speed = gui.add_slider(
        "speed ×",
        *SPEED_RANGE,
        0.1,
        commands.speed,
        marks=((0.1, "0.1"), (1.0, "1"), (2.0, "2"), (3.0, "3"), (4.0, "4")),
        hint="Simulated seconds per real second",
    )
    sim_time = gui.add_number("sim time [s]", 0.0, step=0.01, disabled=True)
    rtf = gui.add_number("real-time ×", 0.0, step=0.01, disabled=True, hint="Measured simulated s per wall s")
    trajectory = gui.add_dropdown("trajectory", tuple(TRAJECTORIES), initial_value=sc.trajectory)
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
        "speed": speed,
        "sim_time": sim_time,
        "rtf": rtf,
        "trajectory": trajectory,
        "follow": follow,
        "trails": trails,
        "download_csv": download_csv,
        "download_png": download_png,
        "download_page": download_page,
    }


def _controller_tab(gui: viser.GuiApi, commands: Commands, bounds: Bounds) -> dict[str, Any]:
    """The Controller tab: the controller, its comparison twin and the gains (Eqs. (24)-(26), (34), (45))."""
    sc = commands.scenario
    controller = gui.add_dropdown("controller", tuple(CONTROLLERS), initial_value=sc.controller)
    controller_info = gui.add_markdown(controller_markdown(sc.controller))
    compare = gui.add_dropdown(
        "compare with",
        COMPARE_CHOICES,
        initial_value=commands.compare or COMPARE_OFF,
        hint="A translucent orange twin runs the same scenario and force under this controller "
        "(the plots get a chart of both errors); choosing restarts both at t = 0",
    )
    lam = LogSlider(gui, "Λ", 0.2, 20.0, sc.lam[0], "Λ of Eq. (24) [1/s]: how fast errors decay on s = 0.", bounds)
    K = LogSlider(gui, "K", *K_RANGE, sc.K[0], "K of Eq. (26) [N s/m]: feedback on s.", bounds)
    Kf = LogSlider(
        gui, "K_f", *KF_RANGE, sc.Kf[0], "K_f of Eq. (34): F̂ moves at rate s / K_f (smaller: faster).", bounds
    )
    Ku = LogSlider(
        gui, "K_u", 0.1, 100.0, sc.Ku[0], "K_u of Eq. (45): Ψ̂ moves at rate Yᵀs / K_u (larger: slower).", bounds
    )
    paper_gains = gui.add_button("Paper defaults", icon=viser.Icon.RESTORE, hint="Λ=2, K=100, K_f=5e-3, K_u=2")
    return {
        "controller": controller,
        "controller_info": controller_info,
        "compare": compare,
        "lam": lam,
        "K": K,
        "Kf": Kf,
        "Ku": Ku,
        "paper_gains": paper_gains,
    }


def _force_tab(gui: viser.GuiApi, commands: Commands, bounds: Bounds) -> dict[str, Any]:
    """The Force tab: the force profile, its amplitude and period, the drag spring."""
    sc = commands.scenario
    force = gui.add_dropdown("force", force_types(), initial_value=sc.force)
    force_x = gui.add_slider("F_x [N]", -150.0, 150.0, 1.0, float(min(max(sc.force_x, -150.0), 150.0)))
    force_y = gui.add_slider("F_y [N]", -150.0, 150.0, 1.0, float(min(max(sc.force_y, -150.0), 150.0)))
    force_period = gui.add_slider("period [s]", 1.0, 30.0, 0.5, float(min(max(sc.force_period, 1.0), 30.0)))
    gui.add_markdown(
        "**drag**: pull the gizmo at the end-effector; a spring F = k_s (p_handle − p_ee), "
        "at most F_max, pushes it. Release: F = 0.  \n"
        "Arrows: **red** true F, **blue** estimate F̂; 10 cm = 10 N."
    )
    k_s = LogSlider(gui, "k_s", *K_S_RANGE, commands.spring.k_s, "Drag spring stiffness [N/m].", bounds)
    F_max = gui.add_slider("F_max [N]", *F_MAX_RANGE, 5.0, commands.spring.F_max)
    return {
        "force": force,
        "force_x": force_x,
        "force_y": force_y,
        "force_period": force_period,
        "k_s": k_s,
        "F_max": F_max,
    }


def _plant_tab(gui: viser.GuiApi, commands: Commands, bounds: Bounds) -> dict[str, Any]:
    """The Plant tab: how the real robot differs from the controller's model, and the force sensor."""
    sc = commands.scenario
    gui.add_markdown("The real robot differs from the controller's model; **the controller is not told**.")
    payload = gui.add_slider("payload [kg]", 0.0, 10.0, 0.1, float(min(sc.payload, 10.0)))
    param_scale = gui.add_slider("mass × ", 0.25, 3.0, 0.05, float(min(max(sc.param_scale, 0.25), 3.0)))
    sensor_noise = gui.add_slider("sensor σ [N]", 0.0, 20.0, 0.5, float(min(sc.sensor_noise, 20.0)))
    bias_x = gui.add_slider("sensor bias x [N]", *BIAS_RANGE, 0.5, _clip(sc.sensor_bias[0], BIAS_RANGE))
    bias_y = gui.add_slider("sensor bias y [N]", *BIAS_RANGE, 0.5, _clip(sc.sensor_bias[1], BIAS_RANGE))
    gui.add_markdown(
        "payload: point mass at the end-effector · mass ×: every mass and inertia · "
        "sensor σ and bias: noise and offset of the force sensor, which only the `measured` "
        "controller reads."
    )
    return {
        "payload": payload,
        "param_scale": param_scale,
        "sensor_noise": sensor_noise,
        "bias_x": bias_x,
        "bias_y": bias_y,
    }


def _limit(p: Panels) -> None:
    """What each input may hold (`Bounds`): the slider ranges and the dropdown options."""
    for handle, lo, hi in (
        (p.speed, *SPEED_RANGE),
        (p.force_x, -150.0, 150.0),
        (p.force_y, -150.0, 150.0),
        (p.force_period, 1.0, 30.0),
        (p.F_max, *F_MAX_RANGE),
        (p.payload, 0.0, 10.0),
        (p.param_scale, 0.25, 3.0),
        (p.sensor_noise, 0.0, 20.0),
        (p.bias_x, *BIAS_RANGE),
        (p.bias_y, *BIAS_RANGE),
    ):
        p.bounds.range(handle, lo, hi)
    p.bounds.choice(p.trajectory, tuple(TRAJECTORIES))
    p.bounds.choice(p.controller, tuple(CONTROLLERS))
    p.bounds.choice(p.compare, COMPARE_CHOICES)
    p.bounds.choice(p.force, force_types())


def _lockable(p: Panels) -> list[Any]:
    """Every input a locked panel disables (view options and downloads stay enabled)."""
    return [
        p.reset_now,
        p.play,
        p.step,
        p.reset,
        p.speed,
        p.trajectory,
        p.trails,
        p.controller,
        p.compare,
        p.lam.handle,
        p.K.handle,
        p.Kf.handle,
        p.Ku.handle,
        p.paper_gains,
        p.force,
        p.force_x,
        p.force_y,
        p.force_period,
        p.k_s.handle,
        p.F_max,
        p.payload,
        p.param_scale,
        p.sensor_noise,
        p.bias_x,
        p.bias_y,
    ]


def guarded(p: Panels, commands: Commands, fn: Callable[..., object]) -> Callable[..., None]:
    """A settings callback: ignores echoes of `Panels.show`, asks the gate, checks the value, catches errors.

    For callbacks given a GuiEvent (on_update/on_click) the event's widget is checked by `Bounds`.
    """
    safe = commands.guard(fn)

    def call(*args: Any) -> None:
        if p.echo.muted:
            return
        if not p.gate.allowed():
            p.gate.refused()
            return
        target = getattr(args[0], "target", None) if args else None
        if target is not None and not p.bounds.accept(target):
            commands.notify(f"refused a value outside what {target.label!r} offers")
            return
        safe(*args)

    return call


def _wire(p: Panels, commands: Commands) -> None:
    """Callbacks: each one sets a target or posts a command, nothing slow."""
    runner = commands.runner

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
        commands.set_paused(not runner.paused)

    for button in (p.reset, p.reset_now):
        button.on_click(live(lambda _: commands.reset()))
    p.play.on_click(live(on_play))
    p.step.on_click(live(lambda _: commands.step(0.1)))
    p.speed.on_update(live(lambda _: commands.set_speed(float(p.speed.value))))
    p.trajectory.on_update(live(lambda _: commands.change(trajectory=p.trajectory.value)))

    def on_controller(_: Any) -> None:
        p.controller_info.content = controller_markdown(p.controller.value)
        commands.change(controller=p.controller.value)

    p.controller.on_update(live(on_controller))
    p.compare.on_update(
        live(lambda _: commands.set_compare(None if p.compare.value == COMPARE_OFF else str(p.compare.value)))
    )
    p.lam.on_change(commands.guard(lambda v: commands.change(lam=(v,))), accept_log)
    p.K.on_change(commands.guard(lambda v: commands.change(K=(v,))), accept_log)
    p.Kf.on_change(commands.guard(lambda v: commands.change(Kf=(v,))), accept_log)
    p.Ku.on_change(commands.guard(lambda v: commands.change(Ku=(v,))), accept_log)

    def on_paper(_: Any) -> None:
        sc = commands.change(lam=PAPER.lam, K=PAPER.K, Kf=PAPER.Kf, Ku=PAPER.Ku)
        p.show(sc)

    p.paper_gains.on_click(live(on_paper))
    p.force.on_update(live(lambda _: commands.change(force=p.force.value)))
    p.force_x.on_update(live(lambda _: commands.change(force_x=float(p.force_x.value))))
    p.force_y.on_update(live(lambda _: commands.change(force_y=float(p.force_y.value))))
    p.force_period.on_update(live(lambda _: commands.change(force_period=float(p.force_period.value))))

    def on_spring(_: Any = None) -> None:
        commands.set_spring(p.k_s.value, float(p.F_max.value))

    p.k_s.on_change(commands.guard(on_spring), accept_log)
    p.F_max.on_update(live(on_spring))
    p.payload.on_update(live(lambda _: commands.change(payload=float(p.payload.value))))
    p.param_scale.on_update(live(lambda _: commands.change(param_scale=float(p.param_scale.value))))
    p.sensor_noise.on_update(live(lambda _: commands.change(sensor_noise=float(p.sensor_noise.value))))

    def on_bias(_: Any) -> None:
        commands.change(sensor_bias=(float(p.bias_x.value), float(p.bias_y.value)))

    p.bias_x.on_update(live(on_bias))
    p.bias_y.on_update(live(on_bias))
