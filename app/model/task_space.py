"""The task-space model (22) and its regressor, compiled from `app.model.planar` (numba).

What a student's controller reads through `obs` (`app.control.observation`, whose buffer
`app.control.obs_buffer` fills): the kinematics once per RK4 stage, and M_x, C_x or Y only when
the controller asks for them. Every kernel takes the body Jacobians of `planar.body_kinematics`,
so the kinematics are computed once per stage; the `_into` forms write into the caller's arrays
and a flat scratch (no allocation), the others are their allocating wrappers.

With the reduced model (14), M_c eta_ddot + C_c eta_dot = tau + J^T F, and X_dot = J_e eta_dot:
M_x = J_e^-T M_c J_e^-1 and C_x = J_e^-T (C_c - M_c J_e^-1 J_e_dot) J_e^-1 (Eq. (22)); G_x = 0
(the robot moves in a horizontal plane).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from app.model import planar
from app.model.linalg import matmul_into, matmul_tn_into, matvec_into, stage_kernel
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


#: Length of the flat scratch array `task_model_into` and `task_regressor_into` carve their temporaries from.
SCRATCH = 148


@stage_kernel()
def task_model_into(P, P_dot, u, rates, geo, beta, scratch, M_x, C_x):  # type: ignore[no-untyped-def]
    """M_x (4 x 4) and C_x (4 x 4) of Eq. (22) for planar parameters beta, into M_x and C_x."""
    M_c, C_c = scratch[0:16].reshape((4, 4)), scratch[16:32].reshape((4, 4))
    J_inv, J_e_dot = scratch[32:48].reshape((4, 4)), scratch[48:64].reshape((4, 4))
    T1, T2 = scratch[64:80].reshape((4, 4)), scratch[80:96].reshape((4, 4))
    Y_c, e, zero, col = (
        scratch[96:136].reshape((4, planar.N_BETA)),
        scratch[136:140],
        scratch[140:144],
        scratch[144:148],
    )
    planar.reduced_inertia_into(P, u, geo, beta, M_c)
    for i in range(4):
        zero[i] = 0.0
    for j in range(4):
        for i in range(4):
            e[i] = 1.0 if i == j else 0.0
        planar.reduced_regressor_into(P, P_dot, u, rates, geo, zero, e, Y_c)
        matvec_into(Y_c, beta, col)
        for i in range(4):
            C_c[i, j] = col[i]
        planar.solve_extended_jacobian_into(P, e, col)  # column j of J_e^-1
        for i in range(4):
            J_inv[i, j] = col[i]
    for j in range(4):
        for r in range(2):
            J_e_dot[r, j] = P_dot[EE, r, j]
            J_e_dot[2 + r, j] = P_dot[ARM_BASE, r, j]
    matmul_tn_into(J_inv, M_c, T1)  # M_x = J_e^-T M_c J_e^-1
    matmul_into(T1, J_inv, M_x)
    matmul_into(M_c, J_inv, T1)  # C_x = J_e^-T (C_c - M_c J_e^-1 J_e_dot) J_e^-1
    matmul_into(T1, J_e_dot, T2)
    for i in range(4):
        for j in range(4):
            C_c[i, j] -= T2[i, j]
    matmul_tn_into(J_inv, C_c, T1)
    matmul_into(T1, J_inv, C_x)


@njit(cache=True)
def task_inertia_coriolis(P, P_dot, u, rates, geo, beta):  # type: ignore[no-untyped-def]
    """M_x (4 x 4) and C_x (4 x 4) of Eq. (22) for planar parameters beta."""
    M_x, C_x = np.empty((4, 4)), np.empty((4, 4))
    task_model_into(P, P_dot, u, rates, geo, beta, np.empty(SCRATCH), M_x, C_x)
    return M_x, C_x


@stage_kernel()
def task_regressor_into(P, P_dot, u, rates, geo, Pi, X_dot_r, X_ddot_r, scratch, Y):  # type: ignore[no-untyped-def]
    """Y (4 x 8) with Y Psi = M_x(Psi) X_ddot_r + C_x(Psi) X_dot_r + G_x(Psi) (Property 6), into Y.

    eta_dot_r = J_e^-1 X_dot_r and eta_ddot_r = J_e^-1 (X_ddot_r - J_e_dot eta_dot_r) (from (21)),
    so Y = J_e^-T Y_c(eta_dot_r, eta_ddot_r) Pi with Y_c the reduced regressor.
    """
    m = Pi.shape[1]
    eta_dot_r, rhs, eta_ddot_r, col = scratch[0:4], scratch[4:8], scratch[8:12], scratch[12:16]
    z, Y_beta, Y_c = (
        scratch[16:20],
        scratch[20:60].reshape((4, planar.N_BETA)),
        scratch[60 : 60 + 4 * m].reshape((4, m)),
    )
    planar.solve_extended_jacobian_into(P, X_dot_r, eta_dot_r)
    for i in range(2):
        rhs[i] = X_ddot_r[i] - planar.row_dot(P_dot, EE, i, eta_dot_r)
        rhs[2 + i] = X_ddot_r[2 + i] - planar.row_dot(P_dot, ARM_BASE, i, eta_dot_r)
    planar.solve_extended_jacobian_into(P, rhs, eta_ddot_r)
    planar.reduced_regressor_into(P, P_dot, u, rates, geo, eta_ddot_r, eta_dot_r, Y_beta)
    matmul_into(Y_beta, Pi, Y_c)
    for k in range(m):
        for i in range(4):
            col[i] = Y_c[i, k]
        planar.solve_extended_jacobian_transpose_into(P, col, z)
        for i in range(4):
            Y[i, k] = z[i]


@njit(cache=True)
def task_regressor(P, P_dot, u, rates, geo, Pi, X_dot_r, X_ddot_r):  # type: ignore[no-untyped-def]
    """Y (4 x 8) with Y Psi = M_x(Psi) X_ddot_r + C_x(Psi) X_dot_r + G_x(Psi) (Property 6)."""
    Y = np.empty((4, Pi.shape[1]))
    task_regressor_into(P, P_dot, u, rates, geo, Pi, X_dot_r, X_ddot_r, np.empty(SCRATCH), Y)
    return Y
