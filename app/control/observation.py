"""`obs`: what a student's `control(obs)` reads in one RK4 stage (the contract of `app.student`).

Building one is cheap: one compiled call for the kinematics (X, X_dot, J_e, J_e_dot). The model
terms M_x, C_x (Eq. (22), nominal Psi) and the regressor Y are compiled calls made only when the
controller reads them, M_x and C_x together and at most once per stage. Every array is either
made fresh for this call (q, eta_dot, state, X, J_e, ...) or shared and read-only (the reference,
the sensor reading, the gains, psi_nominal, E_x), so a controller cannot change the simulator's
state through `obs`. (Kernels get owned arrays: numba takes ~4x longer to accept a slice.)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from app.model import task_space

#: E_x = J_e^-T J^T = [I_2; 0]: the force enters the end-effector rows of (22) only.
E_X = np.vstack([np.eye(2), np.zeros((2, 2))])
E_X.flags.writeable = False


def read_only(a: np.ndarray) -> np.ndarray:
    """The same array, marked read-only (no copy)."""
    a.flags.writeable = False
    return a


class ControllerModel(NamedTuple):
    """What a student's controller is told: the URDF's kinematics and Psi, and the gains as set."""

    geo: np.ndarray  #: [r, b, d, L_a, L_1, L_2] from the URDF
    Pi: np.ndarray  #: (10, 8) beta = Pi Psi
    psi_nominal: np.ndarray  #: (8,) the URDF's Psi (read-only)
    beta_nominal: np.ndarray  #: (10,) Pi psi_nominal
    lam: np.ndarray  #: (4,) read-only
    K: np.ndarray  #: (4,) read-only
    Kf: np.ndarray  #: (2,) read-only
    Ku: np.ndarray  #: (8,) read-only

    @classmethod
    def make(
        cls, geo: np.ndarray, Pi: np.ndarray, psi_nominal: np.ndarray, gains: tuple[np.ndarray, ...]
    ) -> ControllerModel:
        """Read-only copies of everything a controller may read."""
        lam, K, Kf, Ku = (read_only(np.array(g, dtype=float)) for g in gains)
        psi = read_only(np.array(psi_nominal, dtype=float))
        return cls(geo, Pi, psi, Pi @ psi, lam, K, Kf, Ku)


class Observation:
    """One stage's observation; attributes as in `app.student.Observation`."""

    __slots__ = (
        "C_x_",
        "F_sensor",
        "J_e",
        "J_e_dot",
        "K",
        "Kf",
        "Ku",
        "M_x_",
        "X",
        "X_dot",
        "Xd",
        "Xd_ddot",
        "Xd_dot",
        "_bodies",
        "_model",
        "eta_dot",
        "lam",
        "psi_nominal",
        "q",
        "state",
        "t",
    )

    E_x = E_X

    def __init__(
        self, t: float, y: np.ndarray, ref: np.ndarray, F_sensor: np.ndarray, state: np.ndarray, model: ControllerModel
    ) -> None:
        """Observe plant state y = [q (7), eta_dot (4)] at time t; ref (3, 4) = X_d and derivatives."""
        self.t = t
        self.q = y[0:7].copy()
        self.eta_dot = y[7:11].copy()
        self.X, self.X_dot, self.J_e, self.J_e_dot, P, P_dot, u, rates = task_space.task_kinematics(
            self.q, self.eta_dot, model.geo
        )
        self.Xd, self.Xd_dot, self.Xd_ddot = ref[0], ref[1], ref[2]
        self.F_sensor = F_sensor
        self.state = state.copy()
        self.lam, self.K, self.Kf, self.Ku = model.lam, model.K, model.Kf, model.Ku
        self.psi_nominal = model.psi_nominal
        self._bodies = (P, P_dot, u, rates)
        self._model = model
        self.M_x_: np.ndarray | None = None
        self.C_x_: np.ndarray | None = None

    def bodies(self) -> tuple[np.ndarray, ...]:
        """The body Jacobians P, P_dot, link directions and rates (for the plant's step)."""
        return self._bodies

    def _task_model(self) -> None:
        P, P_dot, u, rates = self._bodies
        m = self._model
        self.M_x_, self.C_x_ = task_space.task_inertia_coriolis(P, P_dot, u, rates, m.geo, m.beta_nominal)

    @property
    def M_x(self) -> np.ndarray:
        """(4, 4) task-space inertia of Eq. (22), nominal Psi."""
        if self.M_x_ is None:
            self._task_model()
        assert self.M_x_ is not None
        return self.M_x_

    @property
    def C_x(self) -> np.ndarray:
        """(4, 4) task-space Coriolis matrix of Eq. (22), nominal Psi."""
        if self.C_x_ is None:
            self._task_model()
        assert self.C_x_ is not None
        return self.C_x_

    @property
    def G_x(self) -> np.ndarray:
        """(4,) task-space gravity of Eq. (22): zero in the horizontal plane."""
        return np.zeros(4)

    def regressor(self, X_dot_r: np.ndarray, X_ddot_r: np.ndarray) -> np.ndarray:
        """Y (4, 8) with Y psi = M_x(psi) X_ddot_r + C_x(psi) X_dot_r + G_x(psi), Property 6."""
        P, P_dot, u, rates = self._bodies
        m = self._model
        a = np.ascontiguousarray(X_dot_r, dtype=float).reshape(4)
        b = np.ascontiguousarray(X_ddot_r, dtype=float).reshape(4)
        return task_space.task_regressor(P, P_dot, u, rates, m.geo, m.Pi, a, b)
