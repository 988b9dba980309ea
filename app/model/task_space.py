"""The task-space model (22) and its regressor, compiled from `app.model.planar` (numba).

What a student's controller reads through `obs` (`app.control.observation`): one call per RK4
stage for the kinematics, and M_x, C_x or Y only when the controller asks for them. Every kernel
takes the body Jacobians of `planar.body_kinematics`, so the kinematics are computed once per stage.

With the reduced model (14), M_c eta_ddot + C_c eta_dot = tau + J^T F, and X_dot = J_e eta_dot:
M_x = J_e^-T M_c J_e^-1 and C_x = J_e^-T (C_c - M_c J_e^-1 J_e_dot) J_e^-1 (Eq. (22)); G_x = 0
(the robot moves in a horizontal plane).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from app.model import planar
from app.model.planar import ARM_BASE, EE


@njit(cache=True)
def task_kinematics(q, eta_dot, geo):  # type: ignore[no-untyped-def]
    """X = h(q) (19), X_dot = J_e eta_dot, J_e (20), J_e_dot and the body kinematics, in one call."""
    kin = planar.body_kinematics(q, eta_dot, geo)
    X, P, P_dot, _u, _rates = kin
    J_e = planar.extended_jacobian(P)
    J_e_dot = planar.extended_jacobian_dot(P_dot)
    X_dot = planar.matvec(J_e, eta_dot)
    return X, X_dot, J_e, J_e_dot, P, P_dot, _u, _rates


@njit(cache=True)
def _matmul(A, B):  # type: ignore[no-untyped-def]
    """A B for small dense matrices (numba's @ calls BLAS, slower at 4 x 4)."""
    out = np.zeros((A.shape[0], B.shape[1]))
    for i in range(A.shape[0]):
        for k in range(A.shape[1]):
            a = A[i, k]
            for j in range(B.shape[1]):
                out[i, j] += a * B[k, j]
    return out


@njit(cache=True)
def _inverse_extended_jacobian(P):  # type: ignore[no-untyped-def]
    """J_e^-1 (4 x 4), column by column from the block solve."""
    J_inv = np.empty((4, 4))
    e = np.zeros(4)
    for j in range(4):
        e[:] = 0.0
        e[j] = 1.0
        J_inv[:, j] = planar.solve_extended_jacobian(P, e)
    return J_inv


@njit(cache=True)
def task_inertia_coriolis(P, P_dot, u, rates, geo, beta):  # type: ignore[no-untyped-def]
    """M_x (4 x 4) and C_x (4 x 4) of Eq. (22) for planar parameters beta."""
    M_c = planar.reduced_inertia(P, P_dot, u, rates, geo, beta)
    C_c = np.empty((4, 4))
    zero, e = np.zeros(4), np.zeros(4)
    for j in range(4):
        e[:] = 0.0
        e[j] = 1.0
        C_c[:, j] = planar.matvec(planar.reduced_regressor(P, P_dot, u, rates, geo, zero, e), beta)
    J_inv = _inverse_extended_jacobian(P)
    J_e_dot = planar.extended_jacobian_dot(P_dot)
    J_inv_T = J_inv.T.copy()
    M_x = _matmul(_matmul(J_inv_T, M_c), J_inv)
    C_x = _matmul(_matmul(J_inv_T, C_c - _matmul(_matmul(M_c, J_inv), J_e_dot)), J_inv)
    return M_x, C_x


@njit(cache=True)
def task_regressor(P, P_dot, u, rates, geo, Pi, X_dot_r, X_ddot_r):  # type: ignore[no-untyped-def]
    """Y (4 x 8) with Y Psi = M_x(Psi) X_ddot_r + C_x(Psi) X_dot_r + G_x(Psi) (Property 6).

    eta_dot_r = J_e^-1 X_dot_r and eta_ddot_r = J_e^-1 (X_ddot_r - J_e_dot eta_dot_r) (from (21)),
    so Y = J_e^-T Y_c(eta_dot_r, eta_ddot_r) Pi with Y_c the reduced regressor.
    """
    eta_dot_r = planar.solve_extended_jacobian(P, X_dot_r)
    J_dot_eta_r = np.empty(4)
    J_dot_eta_r[0:2] = planar.matvec(P_dot[EE], eta_dot_r)
    J_dot_eta_r[2:4] = planar.matvec(P_dot[ARM_BASE], eta_dot_r)
    eta_ddot_r = planar.solve_extended_jacobian(P, X_ddot_r - J_dot_eta_r)
    Y_c = _matmul(planar.reduced_regressor(P, P_dot, u, rates, geo, eta_ddot_r, eta_dot_r), Pi)
    Y = np.empty((4, Pi.shape[1]))
    for k in range(Pi.shape[1]):
        Y[:, k] = planar.solve_extended_jacobian_transpose(P, Y_c[:, k].copy())
    return Y


@njit(cache=True)
def plant_rates(q, eta_dot, P, P_dot, u, rates, geo, beta, tau, F):  # type: ignore[no-untyped-def]
    """q_dot = S eta_dot (7) and eta_ddot of the plant (14), for torques tau and force F."""
    eta_ddot = planar.forward_dynamics(P, P_dot, u, rates, geo, beta, eta_dot, tau, F)
    return planar.nullspace_velocity(q, eta_dot, geo), eta_ddot
