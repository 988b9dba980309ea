"""Scenario: one frozen description of a run (controller, gains, trajectory, force, plant, dt).

The same Scenario runs headless (`mm-lab run`), live (`mm-lab serve`) and in a lesson; it is
written into every CSV/JSON so a run can be reproduced from its file.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.control.controllers import CONTROLLERS, is_controller_file, sensor_note
from app.control.gains import AXES, Gains
from app.control.references import TRAJECTORIES
from app.errors import ConfigError
from app.model.dynamics import SINGULAR_SIN_THETA2
from app.sim.forces import force_types
from app.sim.recorder import COLUMNS
from app.sim.schema import Setting, declare, declared

#: Memory per recorder row [bytes]: one float64 per column.
ROW_BYTES = 8 * len(COLUMNS)

#: q(0) of section 5: [x_c, y_c, phi, theta_r, theta_l, theta_1, theta_2].
PAPER_Q0: tuple[float, ...] = (0.0, 0.0, math.pi / 2, 0.0, 0.0, math.pi / 4, -math.pi / 4)

#: Force names older files may carry, and what they mean now.
_FORCE_ALIASES = {"external": "drag"}
#: A run's rows are held in memory: refuse one that would need more than this many [rows].
MAX_ROWS = 5_000_000
#: The force sliders' range [N].
_F = (-150.0, 150.0)


def _controllers() -> Sequence[str]:
    return tuple(CONTROLLERS)


def _trajectories() -> Sequence[str]:
    return tuple(TRAJECTORIES)


def _forces() -> Sequence[str]:
    return force_types(live=True)


def _headless_forces() -> Sequence[str]:
    return force_types(live=False)


def _gain(
    default: float, label: str, help: str, unit: str, n: int, flag: str, metavar: str, gui: tuple[float, float], eq: str
) -> Any:
    """A diagonal gain of the Controller tab (app.control.gains): 1 value (x identity) or n, positive, log slider."""
    return declare((default,), label, help, kind="vector", unit=unit, lo=0.0, lo_open=True, sizes=(1, n), flag=flag,
                   metavar=metavar, tab="Controller", gui_range=gui, log=True, eq=eq)  # fmt: skip


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a run. Defaults are the paper's section 5 with Theorem 3.

    Each field is a setting, declared here once (`app.sim.schema.declare`): its default, and what the
    Scenario's validation, `mm-lab run`'s flag, a link's parameter and the panel's widget make of it.
    Fields are in the order of `mm-lab run --help` (and the docs' generated usage).
    """

    controller: str = declare(
        "adaptive",
        "controller",
        "which of the paper's four controllers runs",
        kind="choice",
        choices=_controllers,
        flag="--controller",
        tab="Controller",
    )
    trajectory: str = declare(
        "paper",
        "trajectory",
        "the desired motion X_d(t) of the end-effector and the platform point",
        kind="choice",
        choices=_trajectories,
        flag="--trajectory",
        tab="Run",
    )
    force: str = declare(
        "constant",
        "force",
        "the external force F(t) on the end-effector",
        kind="choice",
        choices=_forces,
        cli_choices=_headless_forces,
        flag="--force",
        tab="Force",
    )
    force_x: float = declare(
        50.0, "F_x", "F_0 x component", unit="N", flag="--force-x", metavar="N", tab="Force", gui_range=_F, step=1.0
    )
    force_y: float = declare(
        20.0, "F_y", "F_0 y component", unit="N", flag="--force-y", metavar="N", tab="Force", gui_range=_F, step=1.0
    )
    force_period: float = declare(
        10.0,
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
    )
    duration: float = declare(
        30.0, "duration", "simulated time", unit="s", lo=0.0, lo_open=True, hi=86400.0, flag="--duration", metavar="S"
    )
    dt: float = declare(1e-3, "dt", "RK4 step", unit="s", lo=0.0, lo_open=True, hi=0.05, flag="--dt", metavar="S")
    log_dt: float = declare(
        1e-2,
        "log_dt",
        "CSV row period (a whole multiple of dt)",
        unit="s",
        lo=0.0,
        lo_open=True,
        flag="--log-dt",
        metavar="S",
    )
    lam: tuple[float, ...] = _gain(
        2.0, "Λ", "how fast errors decay on s = 0", "1/s", AXES["lam"], "--lambda", "L", (0.2, 20.0), "Eq. (24)"
    )
    K: tuple[float, ...] = _gain(100.0, "K", "feedback on s", "N s/m", AXES["K"], "--k", "K", (10.0, 1e4), "Eq. (26)")
    Kf: tuple[float, ...] = _gain(
        5e-3, "K_f", "F̂ moves at rate s / K_f (smaller: faster)", "", AXES["Kf"], "--kf", "KF", (1e-8, 1e-1), "Eq. (34)"
    )
    Ku: tuple[float, ...] = _gain(
        2.0, "K_u", "Ψ̂ moves at rate Yᵀs / K_u (larger: slower)", "", AXES["Ku"], "--ku", "KU", (0.1, 100.0), "Eq. (45)"
    )
    payload: float = declare(
        0.0,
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
    )
    param_scale: float = declare(
        1.0,
        "mass ×",
        "every plant mass and inertia × this, unknown to the controller",
        lo=0.01,
        hi=100.0,
        flag="--param-scale",
        metavar="X",
        tab="Plant",
        gui_range=(0.25, 3.0),
        step=0.05,
    )
    sensor_noise: float = declare(
        0.0,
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
    )
    sensor_bias: tuple[float, float] = declare(
        (0.0, 0.0),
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
    )
    torque_limit: float = declare(
        math.inf,
        "torque limit",
        "per-motor torque limit",
        unit="N m",
        lo=0.0,
        lo_open=True,
        allow_inf=True,
        flag="--torque-limit",
        metavar="NM",
    )
    seed: int = declare(0, "seed", "sensor-noise seed", kind="int", lo=0.0, flag="--seed")
    psi_hat0: tuple[float, ...] | None = declare(
        None,
        "Ψ̂(0)",
        "initial Ψ̂ of the adaptive controller, in the order m_c, m_w, m_1, m_2, I_c, I_w, I_1, I_2; default zeros",
        kind="vector",
        sizes=(8,),
        optional=True,
        flag="--psi-hat0",
        metavar="P",
    )
    # -- files and lessons only (no flag, no widget) ----------------------------------------------
    q0: tuple[float, ...] = declare(
        PAPER_Q0, "q(0)", "initial configuration [x_c, y_c, φ, θ_r, θ_l, θ_1, θ_2]", kind="vector", sizes=(7,)
    )
    singular_sin: float = declare(
        SINGULAR_SIN_THETA2,
        "singular |sin θ₂|",
        "stop when |sin θ₂| drops below this",
        lo=0.0,
        lo_open=True,
        hi=1.0,
    )
    extra: dict[str, Any] = field(default_factory=dict)  #: free-form notes carried into outputs (not a setting)

    def __post_init__(self) -> None:
        if self.force in _FORCE_ALIASES:
            object.__setattr__(self, "force", _FORCE_ALIASES[self.force])
        for s in SCENARIO_SETTINGS:
            if s.field == "controller" and isinstance(self.controller, str) and is_controller_file(self.controller):
                continue  # a student's controller file: loaded and checked by app.control.student
            s.check(getattr(self, s.field))
        self._check_together()
        self.gains()  # validates the gains

    def _check_together(self) -> None:
        """The rules that involve more than one field (each field's own range is on its declaration)."""
        if self.duration < self.dt:
            raise ConfigError(f"duration ({self.duration} s) must be at least one step dt ({self.dt} s)")
        ratio = self.log_dt / self.dt
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise ConfigError(f"log_dt ({self.log_dt} s) must be a whole multiple of dt ({self.dt} s)")
        if self.force_period < 2 * self.dt:
            raise ConfigError(f"force_period ({self.force_period} s) must be at least 2 dt ({2 * self.dt} s)")
        rows = self.duration / self.log_dt
        if rows > MAX_ROWS:
            raise ConfigError(
                f"duration / log_dt = {rows:.3g} rows would need ~{rows * ROW_BYTES / 1e9:.1f} GB of memory; "
                f"at most {MAX_ROWS:.0e} rows: raise log_dt or shorten the run"
            )

    def rows(self) -> int:
        """How many rows the recorder logs over the whole run (t = 0 included)."""
        return round(self.duration / self.log_dt) + 1

    def gains(self) -> Gains:
        """The validated gain diagonals."""
        return Gains.make(self.lam, self.K, self.Kf, self.Ku)

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings."""
        d = dataclasses.asdict(self)
        d["torque_limit"] = None if math.isinf(self.torque_limit) else self.torque_limit
        return d

    def to_json(self) -> str:
        """One-line JSON of the settings."""
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Scenario:
        """Inverse of to_dict; unknown keys are an error that names them."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ConfigError(f"unknown scenario fields {unknown}; known: {sorted(names)}")
        kw = dict(d)
        if kw.get("torque_limit", 0) is None:
            kw["torque_limit"] = math.inf
        try:
            for key in _VECTOR_FIELDS:
                if kw.get(key) is not None:
                    kw[key] = tuple(float(v) for v in np.ravel(kw[key]))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"scenario field has a wrong type: {exc}") from None
        return cls(**kw)


#: The Settings of the Scenario's fields, in field order (app.sim.settings adds the live app's knobs).
SCENARIO_SETTINGS: tuple[Setting, ...] = declared(Scenario)
_VECTOR_FIELDS = tuple(s.field for s in SCENARIO_SETTINGS if s.kind == "vector")
CONTROLLER_NAMES: tuple[str, ...] = tuple(CONTROLLERS)
