"""Every user-facing setting, declared once: the Scenario's validation, the CLI flags and the GUI come from here.

A `Setting` names a Scenario field (or, with `scope="live"`, a knob of the live app that is not part of
a run's definition: speed, the drag spring) with its label in the paper's notation, unit, valid range,
GUI range and step, log scale, tab, the paper's equation and a one-line help. Consumers:

- `Scenario.__post_init__` checks each field against its Setting (`Setting.check`);
- `app.cli.scenario_options` makes one flag per Setting with `flag` (help text and default generated);
- the live app's panels make one widget per GUI component of each Setting with a `tab`.

Adding a slider is one `Setting(...)` in `SETTINGS` (and a Scenario field when it is part of a run).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from app.control.controllers import CONTROLLERS, sensor_note
from app.control.references import TRAJECTORIES
from app.errors import ConfigError
from app.sim.forces import force_types

Kind = Literal["float", "int", "choice", "vector"]
Scope = Literal["scenario", "live"]
#: The panel tabs, in the order they appear.
TABS: tuple[str, ...] = ("Run", "Controller", "Force", "Plant")


@dataclass(frozen=True)
class Setting:
    """One setting: what it means, what it may hold, and how the CLI and the GUI show it."""

    field: str  #: Scenario field (or live-app knob) name
    label: str  #: short label in the paper's notation (GUI, error messages)
    help: str  #: one line: what it does
    kind: Kind = "float"
    unit: str = ""  #: SI unit, "" when dimensionless
    lo: float = -math.inf  #: smallest valid value (each component for vectors)
    hi: float = math.inf  #: largest valid value
    lo_open: bool = False  #: lo itself is invalid (a value must be > lo)
    allow_inf: bool = False  #: +inf is a valid value (e.g. no torque limit)
    sizes: tuple[int, ...] = ()  #: vectors: the lengths allowed (1 = a scalar x identity)
    optional: bool = False  #: None is valid (vectors)
    choices: Callable[[], Sequence[str]] | None = None  #: choice settings: the valid values
    cli_choices: Callable[[], Sequence[str]] | None = None  #: if the CLI offers fewer (no live drag headless)
    flag: str | None = None  #: CLI option, e.g. "--force-x"; None: not on the command line
    metavar: str | Sequence[str] | None = None
    cli_help: str | Callable[[], str] = ""  #: extra CLI help after the generated text (a callable: made per parser)
    tab: str | None = None  #: GUI tab; None: not in the panel
    gui_range: tuple[float, float] | None = None  #: slider range when narrower than [lo, hi]
    step: float | None = None  #: slider step (linear sliders)
    log: bool = False  #: log-scale slider
    components: tuple[str, ...] = ()  #: vectors in the GUI: one slider per label (default: one, the scalar)
    eq: str = ""  #: the paper's equation, e.g. "Eq. (34)"
    scope: Scope = "scenario"

    @property
    def unit_suffix(self) -> str:
        """' [unit]' or ''."""
        return f" [{self.unit}]" if self.unit else ""

    def options(self) -> tuple[str, ...]:
        """The valid values of a choice setting."""
        return tuple(self.choices()) if self.choices else ()

    def widget_range(self) -> tuple[float, float]:
        """The GUI slider's range."""
        if self.gui_range is not None:
            return self.gui_range
        if not (math.isfinite(self.lo) and math.isfinite(self.hi)):
            raise ConfigError(f"setting {self.field} needs a gui_range for its slider")
        return (self.lo, self.hi)

    def widget_labels(self) -> tuple[str, ...]:
        """One GUI label per widget: a vector's components, or the label itself."""
        return self.components or (self.label + self.unit_suffix,)

    def describe_range(self) -> str:
        """The valid range in words, for error messages and --help."""
        lo = ("> " if self.lo_open else ">= ") + f"{self.lo:g}" if math.isfinite(self.lo) else ""
        hi = f"<= {self.hi:g}" if math.isfinite(self.hi) else ""
        return " and ".join(p for p in (lo, hi) if p)

    def check(self, value: Any) -> None:
        """Raise a ConfigError naming the setting when `value` is not valid for it."""
        if self.kind == "choice":
            if value not in self.options():
                raise ConfigError(f"unknown {self.field} {value!r}; choose one of {list(self.options())}")
            return
        if self.kind == "vector":
            if value is None and self.optional:
                return
            values = tuple(value) if isinstance(value, (tuple, list)) else None
            if values is None or (self.sizes and len(values) not in self.sizes):
                sizes = " or ".join(str(n) for n in self.sizes)
                raise ConfigError(f"{self.field} needs {sizes} values, got {value!r}")
            for v in values:
                self._check_number(v)
            return
        if self.kind == "int" and (isinstance(value, bool) or not isinstance(value, int)):
            raise ConfigError(f"{self.field} must be a whole number, got {value!r}")
        self._check_number(value)

    def _check_number(self, value: Any) -> None:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{self.field} must be a number, got {value!r}")
        if math.isnan(value) or (math.isinf(value) and not (self.allow_inf and value > 0)):
            raise ConfigError(f"{self.field} must be finite, got {value}")
        too_low = value <= self.lo if self.lo_open else value < self.lo
        if too_low or value > self.hi:
            raise ConfigError(f"{self.field} must be {self.describe_range()}{self.unit_suffix}, got {value:g}")


def _controllers() -> Sequence[str]:
    return tuple(CONTROLLERS)


def _trajectories() -> Sequence[str]:
    return tuple(TRAJECTORIES)


def _forces() -> Sequence[str]:
    return force_types(live=True)


def _headless_forces() -> Sequence[str]:
    return force_types(live=False)


def _gain(
    field: str, label: str, help: str, unit: str, n: int, flag: str, metavar: str, gui: tuple[float, float], eq: str
) -> Setting:
    """A diagonal gain of the Controller tab: 1 value (x identity) or n, positive, on a log slider."""
    return Setting(field, label, help, "vector", unit, lo=0.0, lo_open=True, sizes=(1, n), flag=flag,
                   metavar=metavar, tab="Controller", gui_range=gui, log=True, eq=eq)  # fmt: skip


SETTINGS: tuple[Setting, ...] = (
    # -- scenario settings, in the order of `mm-lab run --help` (and the docs' generated usage) --------------
    Setting(
        "controller",
        "controller",
        "which of the paper's four controllers runs",
        kind="choice",
        choices=_controllers,
        flag="--controller",
        tab="Controller",
    ),
    Setting(
        "trajectory",
        "trajectory",
        "the desired motion X_d(t) of the end-effector and the platform point",
        kind="choice",
        choices=_trajectories,
        flag="--trajectory",
        tab="Run",
    ),
    Setting(
        "force",
        "force",
        "the external force F(t) on the end-effector",
        kind="choice",
        choices=_forces,
        cli_choices=_headless_forces,
        flag="--force",
        tab="Force",
    ),
    Setting(
        "force_x",
        "F_x",
        "F_0 x component",
        unit="N",
        flag="--force-x",
        metavar="N",
        tab="Force",
        gui_range=(-150.0, 150.0),
        step=1.0,
    ),
    Setting(
        "force_y",
        "F_y",
        "F_0 y component",
        unit="N",
        flag="--force-y",
        metavar="N",
        tab="Force",
        gui_range=(-150.0, 150.0),
        step=1.0,
    ),
    Setting(
        "force_period",
        "period",
        "period of the sine and square forces",
        unit="s",
        lo=0.0,
        lo_open=True,
        flag="--force-period",
        metavar="S",
        tab="Force",
        gui_range=(1.0, 30.0),
        step=0.5,
    ),
    Setting(
        "duration",
        "duration",
        "simulated time",
        unit="s",
        lo=0.0,
        lo_open=True,
        hi=86400.0,
        flag="--duration",
        metavar="S",
    ),
    Setting("dt", "dt", "RK4 step", unit="s", lo=0.0, lo_open=True, hi=0.05, flag="--dt", metavar="S"),
    Setting(
        "log_dt",
        "log_dt",
        "CSV row period (a whole multiple of dt)",
        unit="s",
        lo=0.0,
        lo_open=True,
        flag="--log-dt",
        metavar="S",
    ),
    _gain("lam", "Λ", "how fast errors decay on s = 0", "1/s", 4, "--lambda", "L", (0.2, 20.0), "Eq. (24)"),
    _gain("K", "K", "feedback on s", "N s/m", 4, "--k", "K", (10.0, 1e4), "Eq. (26)"),
    _gain("Kf", "K_f", "F̂ moves at rate s / K_f (smaller: faster)", "", 2, "--kf", "KF", (1e-8, 1e-1), "Eq. (34)"),
    _gain("Ku", "K_u", "Ψ̂ moves at rate Yᵀs / K_u (larger: slower)", "", 8, "--ku", "KU", (0.1, 100.0), "Eq. (45)"),
    Setting(
        "payload",
        "payload",
        "point mass at the end-effector the controller is not told about",
        unit="kg",
        lo=0.0,
        hi=1000.0,
        flag="--payload",
        metavar="KG",
        tab="Plant",
        gui_range=(0.0, 10.0),
        step=0.1,
    ),
    Setting(
        "param_scale",
        "mass ×",
        "every plant mass and inertia × this, unknown to the controller",
        lo=0.01,
        hi=100.0,
        flag="--param-scale",
        metavar="X",
        tab="Plant",
        gui_range=(0.25, 3.0),
        step=0.05,
    ),
    Setting(
        "sensor_noise",
        "sensor σ",
        "force sensor noise, standard deviation per axis",
        unit="N",
        lo=0.0,
        flag="--sensor-noise",
        metavar="N",
        tab="Plant",
        gui_range=(0.0, 20.0),
        step=0.5,
        cli_help=sensor_note,
    ),
    Setting(
        "sensor_bias",
        "sensor bias",
        "force sensor bias",
        kind="vector",
        unit="N",
        sizes=(2,),
        flag="--sensor-bias",
        metavar=("FX", "FY"),
        tab="Plant",
        gui_range=(-20.0, 20.0),
        step=0.5,
        components=("sensor bias x [N]", "sensor bias y [N]"),
        cli_help=sensor_note,
    ),
    Setting(
        "torque_limit",
        "torque limit",
        "per-motor torque limit",
        unit="N m",
        lo=0.0,
        lo_open=True,
        allow_inf=True,
        flag="--torque-limit",
        metavar="NM",
    ),
    Setting("seed", "seed", "sensor-noise seed", kind="int", lo=0.0, flag="--seed"),
    Setting(
        "psi_hat0",
        "Ψ̂(0)",
        "initial Ψ̂ of the adaptive controller, in the order m_c, m_w, m_1, m_2, I_c, I_w, I_1, I_2; default zeros",
        kind="vector",
        sizes=(8,),
        optional=True,
        flag="--psi-hat0",
        metavar="P",
    ),
    # -- knobs of the live app only ----------------------------------------------------------------
    Setting("speed", "speed ×", "simulated seconds per real second", lo=0.1, hi=4.0, step=0.1, tab="Run", scope="live"),
    Setting(
        "drag_stiffness",
        "k_s",
        "stiffness of the drag handle's spring F = k_s (p_handle − p_ee)",
        unit="N/m",
        lo=20.0,
        hi=2000.0,
        log=True,
        tab="Force",
        scope="live",
    ),
    Setting(
        "drag_max",
        "F_max",
        "largest force the drag spring applies",
        unit="N",
        lo=10.0,
        hi=300.0,
        step=5.0,
        tab="Force",
        scope="live",
    ),
    # -- files and lessons only ---------------------------------------------------------------------
    Setting("q0", "q(0)", "initial configuration [x_c, y_c, φ, θ_r, θ_l, θ_1, θ_2]", kind="vector", sizes=(7,)),
    Setting("singular_sin", "singular |sin θ₂|", "stop when |sin θ₂| drops below this", lo=0.0, lo_open=True, hi=1.0),
)

SETTING: dict[str, Setting] = {s.field: s for s in SETTINGS}
#: Settings that are Scenario fields, and those the command line takes.
SCENARIO_SETTINGS: tuple[Setting, ...] = tuple(s for s in SETTINGS if s.scope == "scenario")
CLI_SETTINGS: tuple[Setting, ...] = tuple(s for s in SETTINGS if s.flag)


def setting(field: str) -> Setting:
    """The named setting, or a ConfigError listing them."""
    try:
        return SETTING[field]
    except KeyError:
        raise ConfigError(f"unknown setting {field!r}; known: {sorted(SETTING)}") from None


def tab_settings(tab: str) -> tuple[Setting, ...]:
    """The settings a GUI tab shows, in declaration order."""
    return tuple(s for s in SETTINGS if s.tab == tab)


def by_flag(name: str) -> Setting:
    """The setting of a CLI option named without its dashes (`kf`, `force-x`, `lambda`)."""
    for s in CLI_SETTINGS:
        if s.flag == "--" + name:
            return s
    raise ConfigError(f"unknown option {name!r}; choose one of {[s.flag.lstrip('-') for s in CLI_SETTINGS if s.flag]}")
