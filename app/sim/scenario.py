"""Scenario: one frozen description of a run (controller, gains, trajectory, force, plant, dt).

The same Scenario runs headless (`mm-lab run`), live (`mm-lab serve`) and in a lesson; it is
written into every CSV/JSON so a run can be reproduced from its file.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.control.controllers import CONTROLLERS, is_controller_file
from app.control.gains import Gains
from app.errors import ConfigError
from app.model.dynamics import SINGULAR_SIN_THETA2
from app.sim.recorder import COLUMNS
from app.sim.settings import SCENARIO_SETTINGS

_VECTOR_FIELDS = tuple(s.field for s in SCENARIO_SETTINGS if s.kind == "vector")
#: Memory per recorder row [bytes]: one float64 per column.
ROW_BYTES = 8 * len(COLUMNS)

#: q(0) of section 5: [x_c, y_c, phi, theta_r, theta_l, theta_1, theta_2].
PAPER_Q0: tuple[float, ...] = (0.0, 0.0, math.pi / 2, 0.0, 0.0, math.pi / 4, -math.pi / 4)

#: Force names older files may carry, and what they mean now.
_FORCE_ALIASES = {"external": "drag"}
#: A run's rows are held in memory: refuse one that would need more than this many [rows].
MAX_ROWS = 5_000_000


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a run. Defaults are the paper's section 5 with Theorem 3."""

    controller: str = "adaptive"  #: none | measured | estimated | adaptive | path/to/file.py (app.control.student)
    trajectory: str = "paper"  #: paper | circle | exciting | hold
    force: str = "constant"  #: none | constant | sine | square | drag (the live handle)
    force_x: float = 50.0  #: F_0 x component [N]
    force_y: float = 20.0  #: F_0 y component [N]
    force_period: float = 10.0  #: period of the sine and square forces [s]
    duration: float = 30.0  #: simulated time [s]
    dt: float = 1e-3  #: RK4 step [s]
    log_dt: float = 1e-2  #: recorder period [s]
    lam: tuple[float, ...] = (2.0,)  #: Lambda diagonal (1 value = scalar x I)
    K: tuple[float, ...] = (100.0,)  #: K diagonal
    Kf: tuple[float, ...] = (5e-3,)  #: K_f diagonal
    Ku: tuple[float, ...] = (2.0,)  #: K_u diagonal
    payload: float = 0.0  #: point mass at the end-effector the controller is not told about [kg]
    param_scale: float = 1.0  #: plant masses and inertias x this, unknown to the controller
    sensor_noise: float = 0.0  #: force sensor noise, standard deviation per axis [N] (measured)
    sensor_bias: tuple[float, float] = (0.0, 0.0)  #: force sensor bias [N] (measured)
    torque_limit: float = math.inf  #: per-motor torque limit [N m]; inf = none
    q0: tuple[float, ...] = PAPER_Q0  #: initial configuration
    psi_hat0: tuple[float, ...] | None = None  #: initial Psi_hat (adaptive); None = zeros
    singular_sin: float = SINGULAR_SIN_THETA2  #: stop when |sin(theta_2)| drops below this
    seed: int = 0  #: sensor-noise seed
    extra: dict[str, Any] = field(default_factory=dict)  #: free-form notes carried into outputs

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
        """The rules that involve more than one field (each field's own range is in app.sim.settings)."""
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


CONTROLLER_NAMES: tuple[str, ...] = tuple(CONTROLLERS)
