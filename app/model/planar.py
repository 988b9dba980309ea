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

import numpy as np
from numba import njit

N_BETA = 10
COM, WHEEL_R, WHEEL_L, ARM_BASE, ELBOW, EE = 0, 1, 2, 3, 4, 5


@njit(cache=True, inline="always")
def dot(a, b):  # type: ignore[no-untyped-def]
    """a . b for short vectors (numba's @ calls BLAS, far slower at this size)."""
    acc = 0.0
    for i in range(a.shape[0]):
        acc += a[i] * b[i]
    return acc


@njit(cache=True)
def matvec(A, x):  # type: ignore[no-untyped-def]
    """A x for small dense A."""
    out = np.zeros(A.shape[0])
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            out[i] += A[i, j] * x[j]
    return out


@njit(cache=True)
def rmatvec(A, x):  # type: ignore[no-untyped-def]
    """A^T x for small dense A."""
    out = np.zeros(A.shape[1])
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            out[j] += A[i, j] * x[i]
    return out


@njit(cache=True)
def solve_spd(M, b):  # type: ignore[no-untyped-def]
    """x with M x = b for a small symmetric positive definite M (Cholesky, no LAPACK call)."""
    n = M.shape[0]
    L = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            acc = M[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = np.sqrt(acc) if i == j else acc / L[j, j]
    z = np.empty(n)
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= L[i, k] * z[k]
        z[i] = acc / L[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        acc = z[i]
        for k in range(i + 1, n):
            acc -= L[k, i] * x[k]
        x[i] = acc / L[i, i]
    return x


@njit(cache=True)
def _link_point(P, P_dot, i, o, L, w, ux, uy, rate):  # type: ignore[no-untyped-def]
    for j in range(4):
        P[i, 0, j] = P[o, 0, j] - L * uy * w[j]
        P[i, 1, j] = P[o, 1, j] + L * ux * w[j]
        P_dot[i, 0, j] = P_dot[o, 0, j] - L * rate * ux * w[j]
        P_dot[i, 1, j] = P_dot[o, 1, j] - L * rate * uy * w[j]


@njit(cache=True)
def body_kinematics(q, eta_dot, geo):  # type: ignore[no-untyped-def]
    """Positions X = h(q) (4,), Jacobians P (6, 2, 4), P_dot (6, 2, 4), link directions, rates."""
    r, b, d, L_a, L_1, L_2 = geo[0], geo[1], geo[2], geo[3], geo[4], geo[5]
    k = r / (2.0 * b)
    phi, a1 = q[2], q[2] + q[5]
    a2 = a1 + q[6]
    phi_dot = k * (eta_dot[0] - eta_dot[1])
    a1_dot = phi_dot + eta_dot[2]
    a2_dot = a1_dot + eta_dot[3]
    c, s = np.cos(phi), np.sin(phi)
    w_phi = np.array([k, -k, 0.0, 0.0])
    w_1 = np.array([k, -k, 1.0, 0.0])
    w_2 = np.array([k, -k, 1.0, 1.0])
    P = np.zeros((6, 2, 4))
    P_dot = np.zeros((6, 2, 4))
    # Axle midpoint: p_m_dot = (r/2)(theta_r_dot + theta_l_dot) u(phi).
    Pm = np.zeros((2, 4))
    Pm_dot = np.zeros((2, 4))
    for j in range(2):
        Pm[0, j], Pm[1, j] = 0.5 * r * c, 0.5 * r * s
        Pm_dot[0, j], Pm_dot[1, j] = -0.5 * r * s * phi_dot, 0.5 * r * c * phi_dot
    # Points fixed on the platform at body offset (vx, vy) from the axle midpoint.
    offsets = ((d, 0.0), (0.0, -b), (0.0, b), (d + L_a, 0.0))
    for i in range(4):
        vx, vy = offsets[i]
        rvx, rvy = c * vx - s * vy, s * vx + c * vy  # R(phi) v
        for j in range(4):
            P[i, 0, j] = Pm[0, j] - rvy * w_phi[j]
            P[i, 1, j] = Pm[1, j] + rvx * w_phi[j]
            P_dot[i, 0, j] = Pm_dot[0, j] - phi_dot * rvx * w_phi[j]
            P_dot[i, 1, j] = Pm_dot[1, j] - phi_dot * rvy * w_phi[j]
    u = np.array([[np.cos(a1), np.sin(a1)], [np.cos(a2), np.sin(a2)]])
    rates = np.array([a1_dot, a2_dot])
    # Link points: p = o + L u(alpha), p_dot = o_dot + L alpha_dot u_perp(alpha).
    _link_point(P, P_dot, ELBOW, ARM_BASE, L_1, w_1, u[0, 0], u[0, 1], a1_dot)
    _link_point(P, P_dot, EE, ELBOW, L_2, w_2, u[1, 0], u[1, 1], a2_dot)
    X = np.empty(4)
    ax, ay = q[0] + L_a * c, q[1] + L_a * s
    X[0] = ax + L_1 * u[0, 0] + L_2 * u[1, 0]
    X[1] = ay + L_1 * u[0, 1] + L_2 * u[1, 1]
    X[2], X[3] = ax, ay
    return X, P, P_dot, u, rates


@njit(cache=True)
def _point_mass_column(Pi, Pi_dot, a, v, out):  # type: ignore[no-untyped-def]
    """out += P^T (P a + P_dot v): a point mass's share of M a + C v."""
    acc0 = dot(Pi[0], a) + dot(Pi_dot[0], v)
    acc1 = dot(Pi[1], a) + dot(Pi_dot[1], v)
    for j in range(4):
        out[j] += Pi[0, j] * acc0 + Pi[1, j] * acc1


@njit(cache=True)
def _first_moment_column(Po, Po_dot, ux, uy, rate, w, a, v, out):  # type: ignore[no-untyped-def]
    """A link's first-moment share: W^T u_perp.(P_o a + P_o_dot v) + P_o^T (u_perp W.a - rate u W.v)."""
    acc0 = dot(Po[0], a) + dot(Po_dot[0], v)
    acc1 = dot(Po[1], a) + dot(Po_dot[1], v)
    wa, wv = dot(w, a), dot(w, v)
    along = -uy * acc0 + ux * acc1
    gx, gy = -uy * wa - rate * ux * wv, ux * wa - rate * uy * wv
    for j in range(4):
        out[j] += w[j] * along + Po[0, j] * gx + Po[1, j] * gy


@njit(cache=True)
def reduced_regressor(P, P_dot, u, rates, geo, a, v):  # type: ignore[no-untyped-def]
    """Y_c (4 x 10) with Y_c beta = M_c(q) a + C_c(q, eta_dot) v, Eq. (14)'s left side."""
    k = geo[0] / (2.0 * geo[1])
    w_phi = np.array([k, -k, 0.0, 0.0])
    w_1 = np.array([k, -k, 1.0, 0.0])
    w_2 = np.array([k, -k, 1.0, 1.0])
    Y = np.zeros((4, N_BETA))
    _point_mass_column(P[COM], P_dot[COM], a, v, Y[:, 0])
    Y[:, 1] = w_phi * dot(w_phi, a)
    _point_mass_column(P[WHEEL_R], P_dot[WHEEL_R], a, v, Y[:, 2])
    _point_mass_column(P[WHEEL_L], P_dot[WHEEL_L], a, v, Y[:, 2])
    Y[0, 3], Y[1, 3] = a[0], a[1]
    _point_mass_column(P[ARM_BASE], P_dot[ARM_BASE], a, v, Y[:, 4])
    _first_moment_column(P[ARM_BASE], P_dot[ARM_BASE], u[0, 0], u[0, 1], rates[0], w_1, a, v, Y[:, 5])
    Y[:, 6] = w_1 * dot(w_1, a)
    _point_mass_column(P[ELBOW], P_dot[ELBOW], a, v, Y[:, 7])
    _first_moment_column(P[ELBOW], P_dot[ELBOW], u[1, 0], u[1, 1], rates[1], w_2, a, v, Y[:, 8])
    Y[:, 9] = w_2 * dot(w_2, a)
    return Y


@njit(cache=True)
def _add_point_inertia(M, m, Pi):  # type: ignore[no-untyped-def]
    """M += m P^T P."""
    for i in range(4):
        for j in range(4):
            M[i, j] += m * (Pi[0, i] * Pi[0, j] + Pi[1, i] * Pi[1, j])


@njit(cache=True)
def _add_link_inertia(M, h, J, Po, ux, uy, w):  # type: ignore[no-untyped-def]
    """M += h (w g^T + g w^T) + J w w^T with g = P_o^T u_perp: a link's first moment and inertia."""
    for i in range(4):
        g_i = -uy * Po[0, i] + ux * Po[1, i]
        for j in range(4):
            g_j = -uy * Po[0, j] + ux * Po[1, j]
            M[i, j] += h * (w[i] * g_j + g_i * w[j]) + J * w[i] * w[j]


@njit(cache=True)
def reduced_inertia(P, P_dot, u, rates, geo, beta):  # type: ignore[no-untyped-def]
    """M_c(q) = S^T M S (4 x 4) for planar parameters beta; equals Y_c(a = e_j, v = 0) beta by column."""
    k = geo[0] / (2.0 * geo[1])
    w_phi = np.array([k, -k, 0.0, 0.0])
    w_1 = np.array([k, -k, 1.0, 0.0])
    w_2 = np.array([k, -k, 1.0, 1.0])
    M = np.zeros((4, 4))
    _add_point_inertia(M, beta[0], P[COM])
    _add_link_inertia(M, 0.0, beta[1], P[COM], 0.0, 0.0, w_phi)
    _add_point_inertia(M, beta[2], P[WHEEL_R])
    _add_point_inertia(M, beta[2], P[WHEEL_L])
    M[0, 0] += beta[3]
    M[1, 1] += beta[3]
    _add_point_inertia(M, beta[4], P[ARM_BASE])
    _add_link_inertia(M, beta[5], beta[6], P[ARM_BASE], u[0, 0], u[0, 1], w_1)
    _add_point_inertia(M, beta[7], P[ELBOW])
    _add_link_inertia(M, beta[8], beta[9], P[ELBOW], u[1, 0], u[1, 1], w_2)
    return M


@njit(cache=True)
def _solve2(m00, m01, m10, m11, y0, y1):  # type: ignore[no-untyped-def]
    det = m00 * m11 - m01 * m10
    return (m11 * y0 - m01 * y1) / det, (m00 * y1 - m10 * y0) / det


@njit(cache=True)
def solve_extended_jacobian(P, y):  # type: ignore[no-untyped-def]
    """x with J_e x = y. J_e = [[A, B], [C, 0]]: rows (ee, arm base), columns (wheels, arm)."""
    A, B, C = P[EE, :, 0:2], P[EE, :, 2:4], P[ARM_BASE, :, 0:2]
    x = np.empty(4)
    x[0], x[1] = _solve2(C[0, 0], C[0, 1], C[1, 0], C[1, 1], y[2], y[3])
    r0 = y[0] - A[0, 0] * x[0] - A[0, 1] * x[1]
    r1 = y[1] - A[1, 0] * x[0] - A[1, 1] * x[1]
    x[2], x[3] = _solve2(B[0, 0], B[0, 1], B[1, 0], B[1, 1], r0, r1)
    return x


@njit(cache=True)
def solve_extended_jacobian_transpose(P, w):  # type: ignore[no-untyped-def]
    """z with J_e^T z = w."""
    A, B, C = P[EE, :, 0:2], P[EE, :, 2:4], P[ARM_BASE, :, 0:2]
    z = np.empty(4)
    z[0], z[1] = _solve2(B[0, 0], B[1, 0], B[0, 1], B[1, 1], w[2], w[3])
    r0 = w[0] - A[0, 0] * z[0] - A[1, 0] * z[1]
    r1 = w[1] - A[0, 1] * z[0] - A[1, 1] * z[1]
    z[2], z[3] = _solve2(C[0, 0], C[1, 0], C[0, 1], C[1, 1], r0, r1)
    return z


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


@njit(cache=True)
def forward_dynamics(P, P_dot, u, rates, geo, beta, eta_dot, tau, F):  # type: ignore[no-untyped-def]
    """eta_ddot = M_c^-1 (tau + J^T F - C_c eta_dot), Eq. (14) with B_c = I, E_c = J^T, G_c = 0."""
    M = reduced_inertia(P, P_dot, u, rates, geo, beta)
    bias = matvec(reduced_regressor(P, P_dot, u, rates, geo, np.zeros(4), eta_dot), beta)
    rhs = tau + rmatvec(P[EE], F) - bias
    return solve_spd(M, rhs)


@njit(cache=True)
def nullspace_velocity(q, eta_dot, geo):  # type: ignore[no-untyped-def]
    """q_dot = S(q) eta_dot, Eq. (7)."""
    r, b, d = geo[0], geo[1], geo[2]
    k = r / (2.0 * b)
    c, s = np.cos(q[2]), np.sin(q[2])
    q_dot = np.empty(7)
    q_dot[0] = k * ((b * c - d * s) * eta_dot[0] + (b * c + d * s) * eta_dot[1])
    q_dot[1] = k * ((b * s + d * c) * eta_dot[0] + (b * s - d * c) * eta_dot[1])
    q_dot[2] = k * (eta_dot[0] - eta_dot[1])
    q_dot[3:] = eta_dot
    return q_dot
