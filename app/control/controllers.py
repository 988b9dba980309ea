"""The four controllers of section 4, as what each assumes known and what each adapts.

All four share the task-space law tau_x = M_x X_ddot_r + C_x X_dot_r + G_x + K s - E_x F_hat and
tau = J_e^T tau_x. They differ only in where F_hat comes from and whether Psi is estimated:

| name       | F_hat                          | model Psi                 | paper            |
|------------|--------------------------------|---------------------------|------------------|
| none       | 0                              | nominal (URDF)            | (26), F_hat = 0  |
| measured   | force sensor (noise, bias)     | nominal                   | Theorem 1, (26)  |
| estimated  | adapted, (34)                  | nominal                   | Theorem 2        |
| adaptive   | adapted, (44)                  | adapted from 0, (45)      | Theorem 3, (43)  |
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from app.errors import ConfigError


class ForceSource(IntEnum):
    """Where the controller's F_hat comes from (the integer is what the compiled law reads)."""

    NONE = 0
    SENSOR = 1
    ESTIMATE = 2


@dataclass(frozen=True)
class ControllerSpec:
    """One of the paper's controllers."""

    name: str
    force_source: ForceSource
    adapts_parameters: bool
    title: str
    equations: str
    from_file: bool = False  #: a student's controller file: it claims tracking whatever it compensates


CONTROLLERS: dict[str, ControllerSpec] = {
    "none": ControllerSpec(
        "none", ForceSource.NONE, False, "Tracking without force compensation", "Eq. (26) with F_hat = 0"
    ),
    "measured": ControllerSpec(
        "measured", ForceSource.SENSOR, False, "Force measured by a sensor (Theorem 1)", "Eq. (26)"
    ),
    "estimated": ControllerSpec(
        "estimated", ForceSource.ESTIMATE, False, "Sensorless force estimation (Theorem 2)", "Eqs. (33)-(34)"
    ),
    "adaptive": ControllerSpec(
        "adaptive", ForceSource.ESTIMATE, True, "Force and parameter estimation (Theorem 3)", "Eqs. (43)-(45)"
    ),
}


def sensor_note() -> str:
    """Which built-in controllers read the force sensor, from their specs ('only the measured controller ...')."""
    readers = [n for n, spec in CONTROLLERS.items() if spec.force_source == ForceSource.SENSOR]
    if len(readers) == 1:
        return f"only the {readers[0]} controller reads the sensor"
    return f"only the {', '.join(readers[:-1])} and {readers[-1]} controllers read the sensor"


def is_controller_file(name: str) -> bool:
    """Whether a controller setting names a student's file (app.control.student) rather than a built-in."""
    return name.endswith(".py")


def controller_spec(name: str) -> ControllerSpec:
    """The named controller, or a ConfigError listing the valid names."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise ConfigError(
            f"unknown controller {name!r}; choose one of {list(CONTROLLERS)} or a controller file (.py)"
        ) from None
