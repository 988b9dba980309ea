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

from app.control.controllers import CONTROLLERS, controller_spec
from app.control.gains import Gains
from app.control.references import TRAJECTORIES
from app.errors import ConfigError
from app.sim.forces import FORCE_TYPES

#: q(0) of section 5: [x_c, y_c, phi, theta_r, theta_l, theta_1, theta_2].
PAPER_Q0: tuple[float, ...] = (0.0, 0.0, math.pi / 2, 0.0, 0.0, math.pi / 4, -math.pi / 4)


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a run. Defaults are the paper's section 5 with Theorem 3."""

    controller: str = "adaptive"  #: none | measured | estimated | adaptive
    trajectory: str = "paper"  #: paper | circle | exciting
    force: str = "constant"  #: none | constant | sine | square | external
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
    singular_sin: float = 1e-3  #: stop when |sin(theta_2)| drops below this
    seed: int = 0  #: sensor-noise seed
    extra: dict[str, Any] = field(default_factory=dict)  #: free-form notes carried into outputs

    def __post_init__(self) -> None:
        controller_spec(self.controller)
        if self.trajectory not in TRAJECTORIES:
            raise ConfigError(f"unknown trajectory {self.trajectory!r}; choose one of {list(TRAJECTORIES)}")
        if self.force not in (*FORCE_TYPES, "external"):
            raise ConfigError(f"unknown force {self.force!r}; choose one of {[*FORCE_TYPES, 'external']}")
        for name in ("duration", "dt", "log_dt", "force_period", "param_scale"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be a finite number > 0, got {value}")
        if self.dt > 0.05:
            raise ConfigError(f"dt = {self.dt} s is too coarse for this robot; use dt <= 0.05 s (default 0.001)")
        if self.log_dt < self.dt:
            raise ConfigError(f"log_dt ({self.log_dt}) must be >= dt ({self.dt})")
        if self.payload < 0 or self.sensor_noise < 0 or not self.torque_limit > 0:
            raise ConfigError("payload and sensor_noise must be >= 0 and torque_limit > 0")
        if len(self.q0) != 7:
            raise ConfigError(
                f"q0 needs 7 values [x_c, y_c, phi, theta_r, theta_l, theta_1, theta_2], got {len(self.q0)}"
            )
        if self.psi_hat0 is not None and len(self.psi_hat0) != 8:
            raise ConfigError(f"psi_hat0 needs 8 values, got {len(self.psi_hat0)}")
        self.gains()  # validates the gains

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
        if kw.get("torque_limit") is None:
            kw["torque_limit"] = math.inf
        for key in ("lam", "K", "Kf", "Ku", "sensor_bias", "q0"):
            if key in kw:
                kw[key] = tuple(float(v) for v in np.ravel(kw[key]))
        if kw.get("psi_hat0") is not None:
            kw["psi_hat0"] = tuple(float(v) for v in kw["psi_hat0"])
        return cls(**kw)


CONTROLLER_NAMES: tuple[str, ...] = tuple(CONTROLLERS)
