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

from app.control.controllers import CONTROLLERS, controller_spec, is_controller_file
from app.control.gains import Gains
from app.control.references import TRAJECTORIES
from app.errors import ConfigError
from app.model.dynamics import SINGULAR_SIN_THETA2
from app.sim.forces import FORCE_TYPES

#: q(0) of section 5: [x_c, y_c, phi, theta_r, theta_l, theta_1, theta_2].
PAPER_Q0: tuple[float, ...] = (0.0, 0.0, math.pi / 2, 0.0, 0.0, math.pi / 4, -math.pi / 4)

_FLOAT_FIELDS = (
    "force_x",
    "force_y",
    "force_period",
    "duration",
    "dt",
    "log_dt",
    "payload",
    "param_scale",
    "sensor_noise",
    "torque_limit",
    "singular_sin",
)
_SEQUENCE_FIELDS = ("lam", "K", "Kf", "Ku", "sensor_bias", "q0", "psi_hat0")


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a run. Defaults are the paper's section 5 with Theorem 3."""

    controller: str = "adaptive"  #: none | measured | estimated | adaptive | path/to/file.py (app.control.student)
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
    singular_sin: float = SINGULAR_SIN_THETA2  #: stop when |sin(theta_2)| drops below this
    seed: int = 0  #: sensor-noise seed
    extra: dict[str, Any] = field(default_factory=dict)  #: free-form notes carried into outputs

    def __post_init__(self) -> None:
        if not isinstance(self.controller, str) or not is_controller_file(self.controller):
            controller_spec(self.controller)
        if self.trajectory not in TRAJECTORIES:
            raise ConfigError(f"unknown trajectory {self.trajectory!r}; choose one of {list(TRAJECTORIES)}")
        if self.force not in (*FORCE_TYPES, "external"):
            raise ConfigError(f"unknown force {self.force!r}; choose one of {[*FORCE_TYPES, 'external']}")
        for name in _FLOAT_FIELDS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value) and not (name == "torque_limit" and value == math.inf):
                raise ConfigError(f"{name} must be finite, got {value}")
        for name in _SEQUENCE_FIELDS:
            values = getattr(self, name)
            if values is not None and not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values
            ):
                raise ConfigError(f"{name} must hold finite numbers, got {values!r}")
        for name in ("duration", "dt", "log_dt", "force_period", "torque_limit"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.dt > 0.05:
            raise ConfigError(f"dt = {self.dt} s is too coarse for this robot; use dt <= 0.05 s (default 0.001)")
        if self.duration < self.dt:
            raise ConfigError(f"duration ({self.duration} s) must be at least one step dt ({self.dt} s)")
        ratio = self.log_dt / self.dt
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise ConfigError(f"log_dt ({self.log_dt} s) must be a whole multiple of dt ({self.dt} s)")
        if self.force_period < 2 * self.dt:
            raise ConfigError(f"force_period ({self.force_period} s) must be at least 2 dt ({2 * self.dt} s)")
        if not 0.01 <= self.param_scale <= 100:
            raise ConfigError(f"param_scale must be in [0.01, 100], got {self.param_scale}")
        if not 0 <= self.payload <= 1000:
            raise ConfigError(f"payload must be in [0, 1000] kg, got {self.payload}")
        if self.sensor_noise < 0 or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"sensor_noise and seed must be >= 0, got {self.sensor_noise}, {self.seed}")
        if len(self.q0) != 7:
            raise ConfigError(
                f"q0 needs 7 values [x_c, y_c, phi, theta_r, theta_l, theta_1, theta_2], got {len(self.q0)}"
            )
        if len(self.sensor_bias) != 2:
            raise ConfigError(f"sensor_bias needs 2 values, got {len(self.sensor_bias)}")
        if self.psi_hat0 is not None and len(self.psi_hat0) != 8:
            raise ConfigError(f"psi_hat0 needs 8 values, got {len(self.psi_hat0)}")
        if not 0 < self.singular_sin < 1:
            raise ConfigError(f"singular_sin must be in (0, 1), got {self.singular_sin}")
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
        if kw.get("torque_limit", 0) is None:
            kw["torque_limit"] = math.inf
        try:
            for key in ("lam", "K", "Kf", "Ku", "sensor_bias", "q0"):
                if key in kw:
                    kw[key] = tuple(float(v) for v in np.ravel(kw[key]))
            if kw.get("psi_hat0") is not None:
                kw["psi_hat0"] = tuple(float(v) for v in np.ravel(kw["psi_hat0"]))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"scenario field has a wrong type: {exc}") from None
        return cls(**kw)


CONTROLLER_NAMES: tuple[str, ...] = tuple(CONTROLLERS)
