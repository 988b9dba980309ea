"""The control and adaptation laws of section 4, compiled (numba).

One law serves all four controllers; `LawParams.force_source` and `LawParams.adapts` are the only
switches, which is exactly the difference between them (see `app.control.controllers`).
The law reads the robot's kinematics (lengths from the URDF) and its own Psi; it never sees the
plant's parameters or the true force (the `measured` controller sees its sensor's reading only).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from app.model import planar
from app.model.planar import ARM_BASE, EE

FORCE_NONE, FORCE_SENSOR, FORCE_ESTIMATE = 0, 1, 2


class LawParams(NamedTuple):
    """What a controller knows: its gains, kinematics and its model of the dynamics."""

    force_source: int  #: FORCE_NONE, FORCE_SENSOR or FORCE_ESTIMATE
    adapts: bool  #: estimate Psi with Eq. (45)
    geo: np.ndarray  #: [r, b, d, L_a, L_1, L_2] from the URDF
    Pi: np.ndarray  #: (10, 8) beta = Pi Psi for the URDF's link centres of mass
    psi_nominal: np.ndarray  #: (8,) the model used when not adapting
    lam: np.ndarray  #: (4,) Lambda diagonal
    K: np.ndarray  #: (4,) K diagonal
    Kf: np.ndarray  #: (2,) K_f diagonal
    Ku: np.ndarray  #: (8,) K_u diagonal
    tau_max: np.ndarray  #: (4,) motor torque limits [N m]; inf = none


@njit(cache=True)
def filtered_error(X, X_dot, Xd, Xd_dot, Xd_ddot, lam):  # type: ignore[no-untyped-def]
    """e, e_dot (23), X_dot_r, X_ddot_r (24) and s = e_dot + Lambda e (25)."""
    e = Xd - X
    e_dot = Xd_dot - X_dot
    X_dot_r = Xd_dot + lam * e
    X_ddot_r = Xd_ddot + lam * e_dot
    return e, e_dot, X_dot_r, X_ddot_r, X_dot_r - X_dot


@njit(cache=True)
def reference_velocity(P, P_dot, X_dot_r, X_ddot_r):  # type: ignore[no-untyped-def]
    """eta_dot_r = J_e^-1 X_dot_r and eta_ddot_r = J_e^-1 (X_ddot_r - J_e_dot eta_dot_r), from (21)."""
    eta_dot_r = planar.solve_extended_jacobian(P, X_dot_r)
    J_dot_eta_r = np.empty(4)
    J_dot_eta_r[0:2] = planar.matvec(P_dot[EE], eta_dot_r)
    J_dot_eta_r[2:4] = planar.matvec(P_dot[ARM_BASE], eta_dot_r)
    eta_ddot_r = planar.solve_extended_jacobian(P, X_ddot_r - J_dot_eta_r)
    return eta_dot_r, eta_ddot_r


@njit(cache=True)
def control_law(kin, eta_dot, F_hat, psi_hat, F_sensor, Xd, Xd_dot, Xd_ddot, law):  # type: ignore[no-untyped-def]
    """tau, F_hat_dot, Psi_hat_dot and the errors (e, e_dot, s) for one state.

    tau_x = Y Psi + K s - E_x F_hat (26)/(33)/(43) with tau = J_e^T tau_x; since
    J_e^T Y = Y_c (the reduced regressor at eta_dot_r, eta_ddot_r) and J_e^T E_x = J^T,
    tau = Y_c Psi + J_e^T K s - J^T F_hat needs no inverse transpose.
    """
    X, P, P_dot, u, rates = kin
    X_dot = np.empty(4)
    X_dot[0:2] = planar.matvec(P[EE], eta_dot)
    X_dot[2:4] = planar.matvec(P[ARM_BASE], eta_dot)
    e, e_dot, X_dot_r, X_ddot_r, s = filtered_error(X, X_dot, Xd, Xd_dot, Xd_ddot, law.lam)
    eta_dot_r, eta_ddot_r = reference_velocity(P, P_dot, X_dot_r, X_ddot_r)
    # Y_c Psi = Y_beta (Pi Psi): two small products instead of forming the (4, 8) matrix.
    Y_beta = planar.reduced_regressor(P, P_dot, u, rates, law.geo, eta_ddot_r, eta_dot_r)
    psi = psi_hat if law.adapts else law.psi_nominal
    if law.force_source == FORCE_SENSOR:
        F_used = F_sensor
    elif law.force_source == FORCE_ESTIMATE:
        F_used = F_hat
    else:
        F_used = np.zeros(2)
    Ks = law.K * s
    tau = planar.matvec(Y_beta, planar.matvec(law.Pi, psi))
    tau += planar.rmatvec(P[EE], Ks[0:2] - F_used) + planar.rmatvec(P[ARM_BASE], Ks[2:4])
    tau = np.minimum(np.maximum(tau, -law.tau_max), law.tau_max)
    F_hat_dot = np.zeros(2)
    if law.force_source == FORCE_ESTIMATE:
        F_hat_dot = -s[0:2] / law.Kf  # force_adaptation, (34)/(44): E_x^T s = s_ee
    psi_hat_dot = np.zeros(8)
    if law.adapts:
        # parameter_adaptation, (45): Y^T s = Pi^T Y_beta^T J_e^-1 s
        w = planar.solve_extended_jacobian(P, s)
        psi_hat_dot = planar.rmatvec(law.Pi, planar.rmatvec(Y_beta, w)) / law.Ku
    return tau, F_hat_dot, psi_hat_dot, F_used, e, e_dot, s
