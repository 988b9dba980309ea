"""Compiled closed form of this robot's reduced and task-space dynamics (numba).

The robot type fixes the structure; every length comes from the URDF (`Geometry.as_array()` =
[r, b, d, L_a, L_1, L_2]) and every inertia from the planar parameters beta (see
`app.model.parameters`). The dynamics are linear in beta: for each parameter k the reduced
"regressor" column is M_c^k a + C_c^k(q, eta_dot) v, so one function gives the plant's
M_c eta_ddot + C_c eta_dot, the controller's M_c eta_ddot_r + C_c eta_dot_r and the regressor Y of
Property 6. `app.model.dynamics` (pinocchio) is the reference these kernels are tested against.

Body points (index into the (6, 2, 4) Jacobian stacks P and P_dot, with p_dot = P eta_dot):
0 platform centre of mass, 1 right wheel, 2 left wheel, 3 arm base, 4 elbow, 5 end-effector.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from app.model.linalg import matvec as matvec  # re-exported: the kernels' helpers, tested with them
from app.model.linalg import matvec_into, solve_spd_into, stage_kernel
from app.model.linalg import rmatvec as rmatvec
from app.model.linalg import solve_spd as solve_spd

N_BETA = 10
COM, WHEEL_R, WHEEL_L, ARM_BASE, ELBOW, EE = 0, 1, 2, 3, 4, 5


class Kinematics(NamedTuple):
    """Body kinematics of one state (see `body_kinematics`); preallocated once, refilled per stage."""

    X: np.ndarray  #: (4,) X = h(q), Eq. (19): end-effector and arm-base positions
    P: np.ndarray  #: (6, 2, 4) point Jacobians, p_dot = P eta_dot
    P_dot: np.ndarray  #: (6, 2, 4) their time derivatives
    u: np.ndarray  #: (2, 2) directions of link 1 and link 2
    rates: np.ndarray  #: (2,) absolute angular rates of link 1 and link 2


class DynamicsWork(NamedTuple):
    """Scratch of `forward_dynamics_into`, allocated once per integration instead of per stage."""

    M: np.ndarray  #: (4, 4) M_c
    L: np.ndarray  #: (4, 4) its Cholesky factor
    Y: np.ndarray  #: (4, 10) regressor at zero acceleration (the bias C_c eta_dot)
    zero: np.ndarray  #: (4,) zeros: that acceleration
    bias: np.ndarray  #: (4,) C_c eta_dot
    rhs: np.ndarray  #: (4,) tau + J^T F - C_c eta_dot


@njit(cache=True)
def kinematics_work():  # type: ignore[no-untyped-def]
    """Uninitialised arrays for `body_kinematics_into`."""
    return Kinematics(np.empty(4), np.empty((6, 2, 4)), np.empty((6, 2, 4)), np.empty((2, 2)), np.empty(2))


@njit(cache=True)
def dynamics_work():  # type: ignore[no-untyped-def]
    """Scratch for `forward_dynamics_into`."""
    return DynamicsWork(
        np.empty((4, 4)), np.empty((4, 4)), np.empty((4, N_BETA)), np.zeros(4), np.empty(4), np.empty(4)
    )


@njit(cache=True, inline="always")
def row_dot(A, i, r, x):  # type: ignore[no-untyped-def]
    """A[i, r] . x over the 4 joint rates (a row of a point Jacobian times a rate vector)."""
    acc = 0.0
    for j in range(4):
        acc += A[i, r, j] * x[j]
    return acc


@njit(cache=True, inline="always")
def weight(k, level, j):  # type: ignore[no-untyped-def]
    """Entry j of w_phi (level 0), w_1 (1), w_2 (2): heading rates phi_dot, alpha_1_dot, alpha_2_dot = w . eta_dot."""
    if j == 0:
        return k
    if j == 1:
        return -k
    return 1.0 if j <= level + 1 else 0.0


@njit(cache=True, inline="always")
def weight_dot(k, level, x):  # type: ignore[no-untyped-def]
    """w . x for the weights of `weight`."""
    acc = 0.0
    for j in range(4):
        acc += weight(k, level, j) * x[j]
    return acc


@njit(cache=True, inline="always")
def _link_point(P, P_dot, i, o, L, k, level, ux, uy, rate):  # type: ignore[no-untyped-def]
    for j in range(4):
        w = weight(k, level, j)
        P[i, 0, j] = P[o, 0, j] - L * uy * w
        P[i, 1, j] = P[o, 1, j] + L * ux * w
        P_dot[i, 0, j] = P_dot[o, 0, j] - L * rate * ux * w
        P_dot[i, 1, j] = P_dot[o, 1, j] - L * rate * uy * w


@stage_kernel()
def body_kinematics_into(q, eta_dot, geo, kin):  # type: ignore[no-untyped-def]
    """Fill kin (a `Kinematics`) for state (q, eta_dot): X = h(q), P, P_dot, link directions, rates."""
    X, P, P_dot, u, rates = kin
    r, b, d, L_a, L_1, L_2 = geo[0], geo[1], geo[2], geo[3], geo[4], geo[5]
    k = r / (2.0 * b)
    phi, a1 = q[2], q[2] + q[5]
    a2 = a1 + q[6]
    phi_dot = k * (eta_dot[0] - eta_dot[1])
    a1_dot = phi_dot + eta_dot[2]
    a2_dot = a1_dot + eta_dot[3]
    c, s = np.cos(phi), np.sin(phi)
    # Axle midpoint: p_m_dot = (r/2)(theta_r_dot + theta_l_dot) u(phi).
    pm_x, pm_y = 0.5 * r * c, 0.5 * r * s
    pmd_x, pmd_y = -0.5 * r * s * phi_dot, 0.5 * r * c * phi_dot
    # Points fixed on the platform at body offset (vx, vy) from the axle midpoint.
    offsets = ((d, 0.0), (0.0, -b), (0.0, b), (d + L_a, 0.0))
    for i in range(4):
        vx, vy = offsets[i]
        rvx, rvy = c * vx - s * vy, s * vx + c * vy  # R(phi) v
        for j in range(2):
            w = weight(k, 0, j)
            P[i, 0, j] = pm_x - rvy * w
            P[i, 1, j] = pm_y + rvx * w
            P_dot[i, 0, j] = pmd_x - phi_dot * rvx * w
            P_dot[i, 1, j] = pmd_y - phi_dot * rvy * w
        for j in range(2, 4):  # the arm joints do not move the platform
            for row in range(2):
                P[i, row, j] = 0.0
                P_dot[i, row, j] = 0.0
    u[0, 0], u[0, 1], u[1, 0], u[1, 1] = np.cos(a1), np.sin(a1), np.cos(a2), np.sin(a2)
    rates[0], rates[1] = a1_dot, a2_dot
    # Link points: p = o + L u(alpha), p_dot = o_dot + L alpha_dot u_perp(alpha).
    _link_point(P, P_dot, ELBOW, ARM_BASE, L_1, k, 1, u[0, 0], u[0, 1], a1_dot)
    _link_point(P, P_dot, EE, ELBOW, L_2, k, 2, u[1, 0], u[1, 1], a2_dot)
    ax, ay = q[0] + L_a * c, q[1] + L_a * s
    X[0] = ax + L_1 * u[0, 0] + L_2 * u[1, 0]
    X[1] = ay + L_1 * u[0, 1] + L_2 * u[1, 1]
    X[2], X[3] = ax, ay


@njit(cache=True)
def body_kinematics(q, eta_dot, geo):  # type: ignore[no-untyped-def]
    """Positions X = h(q) (4,), Jacobians P (6, 2, 4), P_dot (6, 2, 4), link directions, rates."""
    kin = kinematics_work()
    body_kinematics_into(q, eta_dot, geo, kin)
    return kin


@njit(cache=True, inline="always")
def _point_mass_column(P, P_dot, i, a, v, Y, col):  # type: ignore[no-untyped-def]
    """Y[:, col] += P_i^T (P_i a + P_dot_i v): a point mass's share of M a + C v."""
    acc0 = row_dot(P, i, 0, a) + row_dot(P_dot, i, 0, v)
    acc1 = row_dot(P, i, 1, a) + row_dot(P_dot, i, 1, v)
    for j in range(4):
        Y[j, col] += P[i, 0, j] * acc0 + P[i, 1, j] * acc1


@njit(cache=True, inline="always")
def _first_moment_column(P, P_dot, o, ux, uy, rate, k, level, a, v, Y, col):  # type: ignore[no-untyped-def]
    """A link's first-moment share: W^T u_perp.(P_o a + P_o_dot v) + P_o^T (u_perp W.a - rate u W.v)."""
    acc0 = row_dot(P, o, 0, a) + row_dot(P_dot, o, 0, v)
    acc1 = row_dot(P, o, 1, a) + row_dot(P_dot, o, 1, v)
    wa, wv = weight_dot(k, level, a), weight_dot(k, level, v)
    along = -uy * acc0 + ux * acc1
    gx, gy = -uy * wa - rate * ux * wv, ux * wa - rate * uy * wv
    for j in range(4):
        Y[j, col] += weight(k, level, j) * along + P[o, 0, j] * gx + P[o, 1, j] * gy


@njit(cache=True, inline="always")
def _rotor_column(k, level, a, Y, col):  # type: ignore[no-untyped-def]
    """Y[:, col] = w (w . a): a rotational inertia's share (no Coriolis part in the plane)."""
    wa = weight_dot(k, level, a)
    for j in range(4):
        Y[j, col] = weight(k, level, j) * wa


@stage_kernel()
def reduced_regressor_into(P, P_dot, u, rates, geo, a, v, Y):  # type: ignore[no-untyped-def]
    """Y (4 x 10) = Y_c with Y_c beta = M_c(q) a + C_c(q, eta_dot) v, Eq. (14)'s left side."""
    k = geo[0] / (2.0 * geo[1])
    for i in range(4):
        for j in range(N_BETA):
            Y[i, j] = 0.0
    _point_mass_column(P, P_dot, COM, a, v, Y, 0)
    _rotor_column(k, 0, a, Y, 1)
    _point_mass_column(P, P_dot, WHEEL_R, a, v, Y, 2)
    _point_mass_column(P, P_dot, WHEEL_L, a, v, Y, 2)
    Y[0, 3], Y[1, 3] = a[0], a[1]
    _point_mass_column(P, P_dot, ARM_BASE, a, v, Y, 4)
    _first_moment_column(P, P_dot, ARM_BASE, u[0, 0], u[0, 1], rates[0], k, 1, a, v, Y, 5)
    _rotor_column(k, 1, a, Y, 6)
    _point_mass_column(P, P_dot, ELBOW, a, v, Y, 7)
    _first_moment_column(P, P_dot, ELBOW, u[1, 0], u[1, 1], rates[1], k, 2, a, v, Y, 8)
    _rotor_column(k, 2, a, Y, 9)


@njit(cache=True)
def reduced_regressor(P, P_dot, u, rates, geo, a, v):  # type: ignore[no-untyped-def]
    """Y_c (4 x 10) with Y_c beta = M_c(q) a + C_c(q, eta_dot) v, Eq. (14)'s left side."""
    Y = np.empty((4, N_BETA))
    reduced_regressor_into(P, P_dot, u, rates, geo, a, v, Y)
    return Y


@njit(cache=True, inline="always")
def _add_point_inertia(M, m, P, i):  # type: ignore[no-untyped-def]
    """M += m P_i^T P_i."""
    for a in range(4):
        for b in range(4):
            M[a, b] += m * (P[i, 0, a] * P[i, 0, b] + P[i, 1, a] * P[i, 1, b])


@njit(cache=True, inline="always")
def _add_link_inertia(M, h, J, P, o, ux, uy, k, level):  # type: ignore[no-untyped-def]
    """M += h (w g^T + g w^T) + J w w^T with g = P_o^T u_perp: a link's first moment and inertia."""
    for i in range(4):
        g_i = -uy * P[o, 0, i] + ux * P[o, 1, i]
        w_i = weight(k, level, i)
        for j in range(4):
            g_j = -uy * P[o, 0, j] + ux * P[o, 1, j]
            w_j = weight(k, level, j)
            M[i, j] += h * (w_i * g_j + g_i * w_j) + J * w_i * w_j


@stage_kernel()
def reduced_inertia_into(P, u, geo, beta, M):  # type: ignore[no-untyped-def]
    """M = M_c(q) = S^T M S (4 x 4) for planar parameters beta."""
    k = geo[0] / (2.0 * geo[1])
    for i in range(4):
        for j in range(4):
            M[i, j] = 0.0
    _add_point_inertia(M, beta[0], P, COM)
    _add_link_inertia(M, 0.0, beta[1], P, COM, 0.0, 0.0, k, 0)
    _add_point_inertia(M, beta[2], P, WHEEL_R)
    _add_point_inertia(M, beta[2], P, WHEEL_L)
    M[0, 0] += beta[3]
    M[1, 1] += beta[3]
    _add_point_inertia(M, beta[4], P, ARM_BASE)
    _add_link_inertia(M, beta[5], beta[6], P, ARM_BASE, u[0, 0], u[0, 1], k, 1)
    _add_point_inertia(M, beta[7], P, ELBOW)
    _add_link_inertia(M, beta[8], beta[9], P, ELBOW, u[1, 0], u[1, 1], k, 2)


@njit(cache=True)
def reduced_inertia(P, P_dot, u, rates, geo, beta):  # type: ignore[no-untyped-def]
    """M_c(q) = S^T M S (4 x 4) for planar parameters beta; equals Y_c(a = e_j, v = 0) beta by column."""
    M = np.empty((4, 4))
    reduced_inertia_into(P, u, geo, beta, M)
    return M


@njit(cache=True, inline="always")
def _solve2(m00, m01, m10, m11, y0, y1):  # type: ignore[no-untyped-def]
    det = m00 * m11 - m01 * m10
    return (m11 * y0 - m01 * y1) / det, (m00 * y1 - m10 * y0) / det


@stage_kernel()
def solve_extended_jacobian_into(P, y, x):  # type: ignore[no-untyped-def]
    """x (not y) with J_e x = y. J_e = [[A, B], [C, 0]]: rows (ee, arm base), columns (wheels, arm)."""
    x[0], x[1] = _solve2(P[ARM_BASE, 0, 0], P[ARM_BASE, 0, 1], P[ARM_BASE, 1, 0], P[ARM_BASE, 1, 1], y[2], y[3])
    r0 = y[0] - P[EE, 0, 0] * x[0] - P[EE, 0, 1] * x[1]
    r1 = y[1] - P[EE, 1, 0] * x[0] - P[EE, 1, 1] * x[1]
    x[2], x[3] = _solve2(P[EE, 0, 2], P[EE, 0, 3], P[EE, 1, 2], P[EE, 1, 3], r0, r1)


@njit(cache=True)
def solve_extended_jacobian(P, y):  # type: ignore[no-untyped-def]
    """x with J_e x = y."""
    x = np.empty(4)
    solve_extended_jacobian_into(P, y, x)
    return x


@stage_kernel()
def solve_extended_jacobian_transpose_into(P, w, z):  # type: ignore[no-untyped-def]
    """z (not w) with J_e^T z = w, for J_e = [[A, B], [C, 0]] (A, B = P_ee's columns, C = P_arm_base's)."""
    z[0], z[1] = _solve2(P[EE, 0, 2], P[EE, 1, 2], P[EE, 0, 3], P[EE, 1, 3], w[2], w[3])
    r0 = w[0] - P[EE, 0, 0] * z[0] - P[EE, 1, 0] * z[1]
    r1 = w[1] - P[EE, 0, 1] * z[0] - P[EE, 1, 1] * z[1]
    z[2], z[3] = _solve2(P[ARM_BASE, 0, 0], P[ARM_BASE, 1, 0], P[ARM_BASE, 0, 1], P[ARM_BASE, 1, 1], r0, r1)


@njit(cache=True)
def solve_extended_jacobian_transpose(P, w):  # type: ignore[no-untyped-def]
    """z with J_e^T z = w."""
    z = np.empty(4)
    solve_extended_jacobian_transpose_into(P, w, z)
    return z


@stage_kernel()
def extended_jacobian_det(P):  # type: ignore[no-untyped-def]
    """det J_e = det B det C for J_e = [[A, B], [C, 0]] (2 x 2 blocks)."""
    det_B = P[EE, 0, 2] * P[EE, 1, 3] - P[EE, 0, 3] * P[EE, 1, 2]
    det_C = P[ARM_BASE, 0, 0] * P[ARM_BASE, 1, 1] - P[ARM_BASE, 0, 1] * P[ARM_BASE, 1, 0]
    return det_B * det_C


@njit(cache=True)
def extended_jacobian(P):  # type: ignore[no-untyped-def]
    """J_e (4 x 4) = [P_ee; P_arm_base], Eq. (20)."""
    J = np.empty((4, 4))
    J[0:2] = P[EE]
    J[2:4] = P[ARM_BASE]
    return J


@njit(cache=True)
def extended_jacobian_dot(P_dot):  # type: ignore[no-untyped-def]
    """J_e_dot (4 x 4) = [P_dot_ee; P_dot_arm_base]."""
    J = np.empty((4, 4))
    J[0:2] = P_dot[EE]
    J[2:4] = P_dot[ARM_BASE]
    return J


@stage_kernel()
def forward_dynamics_into(P, P_dot, u, rates, geo, beta, eta_dot, tau, F, work, out):  # type: ignore[no-untyped-def]
    """out = eta_ddot = M_c^-1 (tau + J^T F - C_c eta_dot), Eq. (14) with B_c = I, E_c = J^T, G_c = 0."""
    reduced_inertia_into(P, u, geo, beta, work.M)
    reduced_regressor_into(P, P_dot, u, rates, geo, work.zero, eta_dot, work.Y)
    matvec_into(work.Y, beta, work.bias)
    rhs = work.rhs
    for j in range(4):
        rhs[j] = tau[j] + (P[EE, 0, j] * F[0] + P[EE, 1, j] * F[1]) - work.bias[j]
    solve_spd_into(work.M, rhs, work.L, out)


@njit(cache=True)
def forward_dynamics(P, P_dot, u, rates, geo, beta, eta_dot, tau, F):  # type: ignore[no-untyped-def]
    """eta_ddot = M_c^-1 (tau + J^T F - C_c eta_dot), Eq. (14) with B_c = I, E_c = J^T, G_c = 0."""
    out = np.empty(4)
    forward_dynamics_into(P, P_dot, u, rates, geo, beta, eta_dot, tau, F, dynamics_work(), out)
    return out


@stage_kernel()
def nullspace_velocity_into(q, eta_dot, geo, q_dot):  # type: ignore[no-untyped-def]
    """q_dot = S(q) eta_dot, Eq. (7), into q_dot (7,)."""
    r, b, d = geo[0], geo[1], geo[2]
    k = r / (2.0 * b)
    c, s = np.cos(q[2]), np.sin(q[2])
    q_dot[0] = k * ((b * c - d * s) * eta_dot[0] + (b * c + d * s) * eta_dot[1])
    q_dot[1] = k * ((b * s + d * c) * eta_dot[0] + (b * s - d * c) * eta_dot[1])
    q_dot[2] = k * (eta_dot[0] - eta_dot[1])
    for j in range(4):
        q_dot[3 + j] = eta_dot[j]


@njit(cache=True)
def nullspace_velocity(q, eta_dot, geo):  # type: ignore[no-untyped-def]
    """q_dot = S(q) eta_dot, Eq. (7)."""
    q_dot = np.empty(7)
    nullspace_velocity_into(q, eta_dot, geo, q_dot)
    return q_dot
