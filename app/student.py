"""Types for a controller file (optional): `from app.student import Observation, Command`.

A controller file needs nothing from mm-lab: it defines `control(obs)` and returns a dict. Import
these only for autocompletion and type checking, e.g.

    from app.student import Command, Observation

    def control(obs: Observation) -> Command:
        ...

The contract (the docs' "Write your own controller" page): module-level `name` (str, optional),
`n_states` (int >= 0, default 0), `initial_state(scenario)` (optional, default zeros(n_states))
and `control(obs)` (required), called in every RK4 stage. Arrays are numpy, SI units, in the
paper's notation; X stacks the end-effector then the platform point (Eq. (19)).
"""

from __future__ import annotations

from typing import Protocol, Required, TypedDict

import numpy as np

#: The order of psi_nominal and psi_hat: the paper's Psi (Appendix).
PSI_ORDER: tuple[str, ...] = ("m_c", "m_w", "m_1", "m_2", "I_c", "I_w", "I_1", "I_2")


class Observation(Protocol):
    """What `control(obs)` reads: the state, the reference, the sensor, the gains and the model."""

    t: float
    """simulation time of this RK4 stage [s]"""
    q: np.ndarray
    """(7,) `[x_c, y_c, phi, theta_r, theta_l, theta_1, theta_2]` [m, rad]"""
    eta_dot: np.ndarray
    """(4,) joint rates `[theta_r, theta_l, theta_1, theta_2]_dot` [rad/s]"""
    X: np.ndarray
    """(4,) `[x_ee, y_ee, x_p, y_p]` = h(q), Eq. (19) [m]"""
    X_dot: np.ndarray
    """(4,) J_e eta_dot [m/s]"""
    Xd: np.ndarray
    """(4,) desired X_d(t) [m]"""
    Xd_dot: np.ndarray
    """(4,) `[m/s]`"""
    Xd_ddot: np.ndarray
    """(4,) `[m/s^2]`"""
    J_e: np.ndarray
    """(4, 4) extended Jacobian, Eq. (20)"""
    J_e_dot: np.ndarray
    """(4, 4) its time derivative"""
    E_x: np.ndarray
    """(4, 2) [I_2; 0]: how the force enters the task space"""
    F_sensor: np.ndarray
    """(2,) the force sensor's reading (the scenario's noise and bias) [N]"""
    state: np.ndarray
    """(n_states,) the controller's own states, integrated by the simulator"""
    lam: np.ndarray
    """(4,) Lambda diagonal, Eq. (24) [1/s]"""
    K: np.ndarray
    """(4,) K diagonal, Eq. (26)"""
    Kf: np.ndarray
    """(2,) K_f diagonal, Eq. (34)"""
    Ku: np.ndarray
    """(8,) K_u diagonal, Eq. (45)"""
    psi_nominal: np.ndarray
    """(8,) the URDF's Psi, PSI_ORDER"""

    @property
    def M_x(self) -> np.ndarray:
        """(4, 4) task-space inertia of Eq. (22) with the nominal Psi."""
        ...

    @property
    def C_x(self) -> np.ndarray:
        """(4, 4) task-space Coriolis matrix of Eq. (22) with the nominal Psi."""
        ...

    @property
    def G_x(self) -> np.ndarray:
        """(4,) task-space gravity of Eq. (22) (zero: the robot moves in a horizontal plane)."""
        ...

    def regressor(self, X_dot_r: np.ndarray, X_ddot_r: np.ndarray) -> np.ndarray:
        """Y (4, 8) with Y psi = M_x(psi) X_ddot_r + C_x(psi) X_dot_r + G_x(psi) for every psi."""
        ...


class Command(TypedDict, total=False):
    """What `control(obs)` returns (a dict, or any object with these attributes)."""

    tau: Required[np.ndarray]
    """(4,) joint torques `[tau_r, tau_l, tau_1, tau_2]` [N m]"""
    state_dot: np.ndarray
    """(n_states,) d state / dt; required when n_states > 0"""
    F_hat: np.ndarray
    """(2,) the force the controller assumes [N]: plots and CSV f_x_hat, f_y_hat"""
    psi_hat: np.ndarray
    """(8,) the controller's Psi (PSI_ORDER): plots and CSV *_hat"""
