"""Dynamics (pinocchio reference): Eq. (13), the reduced model (14), the task-space model (22) and the
regressor of Property 6, at seeded random states.

Time derivatives of M, M_c and M_x are central finite differences along the motion
(q_dot for M, q_dot = S eta_dot for M_c and M_x); see `central_difference`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from app.model.dynamics import DynamicsModel, controller_model
from app.model.kinematics import nullspace_basis
from app.model.parameters import PSI_NAMES, psi_from_model

H = 1e-6
FD_TOL = 1e-7  # entries of M are O(10) [kg], of M_dot O(10-100) [kg/s]
ZERO4 = np.zeros(4)  # M_c(q) and M_x(q) do not depend on eta_dot


def central_difference(f, q: np.ndarray, direction: np.ndarray, h: float = H) -> np.ndarray:
    return (f(q + h * direction) - f(q - h * direction)) / (2.0 * h)


def assert_skew(N: np.ndarray, atol: float = FD_TOL) -> None:
    np.testing.assert_allclose(N + N.T, 0.0, atol=atol)


def assert_spd(M: np.ndarray) -> None:
    """Symmetric to round-off and positive definite."""
    np.testing.assert_allclose(M, M.T, rtol=0.0, atol=1e-14 * np.abs(M).max())
    assert np.linalg.eigvalsh(M).min() > 0.0


def full_rate(rng: np.random.Generator) -> np.ndarray:
    """An unconstrained q_dot (7,): Eq. (13) holds for any q_dot, not only for S eta_dot."""
    return rng.uniform(-2.0, 2.0, 7)


# -- Eq. (13) -------------------------------------------------------------------------------------
def paper_inertia_matrix(q: np.ndarray, g, psi: np.ndarray) -> np.ndarray:
    """The Appendix's M(q), with the corrected p-terms of model-notes.md, mapped to relative angles.

    The paper prints M in absolute link angles a_1 = phi + theta_1, a_2 = phi + theta_1 + theta_2.
    With q_abs = T q_rel the kinetic energy 1/2 q_dot_abs^T M_abs q_dot_abs gives M_rel = T^T M_abs T.

    The printed *structure* is exact for this robot, including its zeros: no coupling between the
    wheel angles and anything else, M[theta_w, theta_w] = I_w alone. That holds because a wheel's
    kinetic energy is 1/2 m_w |v|^2 (its centre is a platform point, in p1, p2, p5) plus
    1/2 I_w theta_dot^2 (spin): Table 2 has no wheel inertia about a vertical or radial axis, and the
    URDF sets those to 0. With I_d = I_xx = I_zz != 0 each wheel would add I_d to M[phi, phi]
    (see `test_printed_zeros_assume_no_vertical_wheel_inertia`). Only the p-terms are misprinted
    (p2's -2 m_w d, p11's L_1), as model-notes.md records.
    """
    m_c, m_w, m_1, m_2, I_c, I_w, I_1, I_2 = psi
    La, L1, Lc1, Lc2, b, d = g.L_a, g.L_1, g.L_c1, g.L_c2, g.b, g.d
    phi = q[2]
    a1 = phi + q[5]
    a2 = a1 + q[6]
    p1 = m_c + 2 * m_w + m_1 + m_2
    p2 = La * (m_1 + m_2) - 2 * m_w * d
    p3 = m_1 * Lc1 + m_2 * L1
    p4 = m_2 * Lc2
    p5 = I_c + 2 * m_w * (b**2 + d**2) + (m_1 + m_2) * La**2
    p6 = I_1 + m_1 * Lc1**2 + m_2 * L1**2
    p7 = I_w
    p8 = La * (m_1 * Lc1 + m_2 * L1) * np.cos(a1 - phi)
    p9 = m_2 * La * Lc2 * np.cos(a2 - phi)
    p10 = I_2 + m_2 * Lc2**2
    p11 = m_2 * L1 * Lc2 * np.cos(a1 - a2)
    s, c = np.sin, np.cos
    M_abs = np.array(
        [
            [p1, 0, -p2 * s(phi), 0, 0, -p3 * s(a1), -p4 * s(a2)],
            [0, p1, p2 * c(phi), 0, 0, p3 * c(a1), p4 * c(a2)],
            [-p2 * s(phi), p2 * c(phi), p5, 0, 0, p8, p9],
            [0, 0, 0, p7, 0, 0, 0],
            [0, 0, 0, 0, p7, 0, 0],
            [-p3 * s(a1), p3 * c(a1), p8, 0, 0, p6, p11],
            [-p4 * s(a2), p4 * c(a2), p9, 0, 0, p11, p10],
        ]
    )
    T = np.eye(7)
    T[5, 2] = 1.0  # a_1 = phi + theta_1
    T[6, 2] = T[6, 5] = 1.0  # a_2 = phi + theta_1 + theta_2
    return T.T @ M_abs @ T


def test_M_equals_the_papers_closed_form(plant, robot, states, table_2_psi):
    """pinocchio's M of the URDF = the p-term M with Table 2's values, to 1e-12."""
    for q, _ in states:
        M_paper = paper_inertia_matrix(q, robot.geometry, table_2_psi)
        np.testing.assert_allclose(plant.inertia_matrix(q), M_paper, atol=1e-12)


def test_M_closed_form_holds_for_any_psi(robot, states):
    """The URDF-to-Psi map is right for every parameter, not only for Table 2's values."""
    rng = np.random.default_rng(7)
    for q, _ in states[:4]:
        psi = rng.uniform(0.1, 3.0, 8)
        M = controller_model(robot, psi).inertia_matrix(q)
        np.testing.assert_allclose(M, paper_inertia_matrix(q, robot.geometry, psi), atol=1e-12)


def test_printed_zeros_assume_no_vertical_wheel_inertia(robot, plant, states):
    """A wheel inertia I_d about its vertical and radial axes would add 2 I_d to M[phi, phi] only."""
    I_d = 0.01
    model = plant.model.copy()
    for wheel in ("wheel_right_joint", "wheel_left_joint"):
        body = model.inertias[model.getJointId(wheel)]
        model.inertias[model.getJointId(wheel)] = pin.Inertia(
            body.mass, body.lever, np.diag([I_d, body.inertia[1, 1], I_d])
        )
    fat = DynamicsModel(robot, model)
    expected = np.zeros((7, 7))
    expected[2, 2] = 2 * I_d
    for q, _ in states[:4]:
        np.testing.assert_allclose(fat.inertia_matrix(q) - plant.inertia_matrix(q), expected, atol=1e-14)


def test_M_is_symmetric_positive_definite(plant, states):
    for q, _ in states:
        M = plant.inertia_matrix(q)
        np.testing.assert_array_equal(M, M.T)  # symmetrized from pinocchio's upper triangle
        assert_spd(M)


def test_M_dot_minus_2C_is_skew(plant, states):
    """Property 2, with M_dot = dM/dq q_dot by central differences."""
    rng = np.random.default_rng(1)
    for q, _ in states:
        q_dot = full_rate(rng)
        M_dot = central_difference(plant.inertia_matrix, q, q_dot)
        C = plant.coriolis_matrix(q, q_dot)
        assert np.abs(C).max() > 0.1  # a dropped C would pass the skew test only with M_dot = 0
        assert_skew(M_dot - 2.0 * C)


def test_C_q_dot_is_the_lagrangian_bias(plant, states):
    """C q_dot = M_dot q_dot - 1/2 d/dq (q_dot^T M q_dot): fixes C q_dot, which skewness alone does not."""
    rng = np.random.default_rng(2)
    for q, _ in states:
        q_dot = full_rate(rng)
        M_dot = central_difference(plant.inertia_matrix, q, q_dot)
        grad = np.array(
            [central_difference(lambda x, v=q_dot: v @ plant.inertia_matrix(x) @ v, q, e) for e in np.eye(7)]
        )
        np.testing.assert_allclose(plant.coriolis_matrix(q, q_dot) @ q_dot, M_dot @ q_dot - 0.5 * grad, atol=FD_TOL)


def test_gravity_vanishes_in_the_horizontal_plane(plant, states):
    for q, _ in states:
        np.testing.assert_allclose(plant.gravity(q), 0.0, atol=1e-12)


# -- Eq. (14) -------------------------------------------------------------------------------------
def test_reduced_dynamics_structure(plant, robot, states):
    """B_c = S^T B = I_4, E_c = S^T E = J^T, G_c = 0."""
    for q, eta_dot in states:
        red = plant.reduced_dynamics(q, eta_dot)
        np.testing.assert_array_equal(red.B_c, np.eye(4))
        np.testing.assert_allclose(red.E_c, plant.extended_jacobian(q)[:2].T, atol=1e-14)
        np.testing.assert_allclose(red.G_c, 0.0, atol=1e-12)
        assert_spd(red.M_c)


def test_reduced_M_c_dot_minus_2C_c_is_skew(plant, robot, states):
    """Remark 2: M_c_dot - 2 C_c is skew, M_c_dot along q_dot = S eta_dot."""
    g = robot.geometry
    for q, eta_dot in states:
        q_dot = nullspace_basis(q, g) @ eta_dot
        M_c_dot = central_difference(lambda x: plant.reduced_dynamics(x, ZERO4).M_c, q, q_dot)
        assert_skew(M_c_dot - 2.0 * plant.reduced_dynamics(q, eta_dot).C_c)


# -- Eq. (22) -------------------------------------------------------------------------------------
def test_task_space_structure(plant, states):
    """E_x = J_e^-T J^T = [I_2; 0] exactly, B_x = J_e^-T, G_x = 0, M_x SPD (Property 4)."""
    for q, eta_dot in states:
        ts = plant.task_space_dynamics(q, eta_dot)
        np.testing.assert_allclose(ts.E_x, np.vstack([np.eye(2), np.zeros((2, 2))]), atol=1e-12)
        np.testing.assert_allclose(ts.B_x, np.linalg.inv(plant.extended_jacobian(q)).T, atol=1e-12)
        np.testing.assert_allclose(ts.G_x, 0.0, atol=1e-10)
        assert_spd(ts.M_x)


def test_task_space_M_x_dot_minus_2C_x_is_skew(plant, robot, states):
    """Property 5, M_x_dot along q_dot = S eta_dot (M_x depends on q only)."""
    g = robot.geometry
    for q, eta_dot in states:
        q_dot = nullspace_basis(q, g) @ eta_dot
        ts = plant.task_space_dynamics(q, eta_dot)
        M_x_dot = central_difference(lambda x: plant.task_space_dynamics(x, ZERO4).M_x, q, q_dot)
        scale = max(1.0, np.abs(M_x_dot).max())
        assert_skew(M_x_dot - 2.0 * ts.C_x, atol=1e-7 * scale)


def test_task_space_model_reproduces_the_reduced_model(plant, states):
    """Eq. (22) is Eq. (14) in X: M_x X_ddot + C_x X_dot + G_x = J_e^-T (M_c eta_ddot + C_c eta_dot + G_c)."""
    rng = np.random.default_rng(3)
    for q, eta_dot in states:
        eta_ddot = rng.normal(size=4)
        J_e, J_e_dot = plant.extended_jacobian(q), plant.extended_jacobian_dot(q, eta_dot)
        X_dot, X_ddot = J_e @ eta_dot, J_e @ eta_ddot + J_e_dot @ eta_dot
        ts, red = plant.task_space_dynamics(q, eta_dot), plant.reduced_dynamics(q, eta_dot)
        lhs = J_e.T @ (ts.M_x @ X_ddot + ts.C_x @ X_dot + ts.G_x)
        np.testing.assert_allclose(lhs, red.M_c @ eta_ddot + red.C_c @ eta_dot + red.G_c, atol=1e-9)


# -- Property 6 -----------------------------------------------------------------------------------
def regressor_samples(plant, states, seed: int = 4, per_state: int = 2):
    rng = np.random.default_rng(seed)
    for q, eta_dot in states:
        for _ in range(per_state):
            yield q, eta_dot, rng.normal(size=4), rng.normal(size=4)


def test_regressor_times_psi_is_the_task_space_dynamics(plant, states):
    psi = psi_from_model(plant.model)
    for q, eta_dot, Xdr, Xddr in regressor_samples(plant, states):
        Y = plant.regressor(q, eta_dot, Xdr, Xddr)
        ts = plant.task_space_dynamics(q, eta_dot)
        expected = ts.M_x @ Xddr + ts.C_x @ Xdr + ts.G_x
        np.testing.assert_allclose(Y @ psi, expected, atol=1e-10 * max(1.0, np.abs(expected).max()))


def test_regressor_is_linear_in_psi(robot, plant, states):
    """Y depends on the kinematics only: any controller model gives the same Y, and Y psi is its dynamics."""
    rng = np.random.default_rng(5)
    psi = rng.uniform(0.05, 5.0, 8)
    model = controller_model(robot, psi)
    for q, eta_dot, Xdr, Xddr in list(regressor_samples(plant, states))[:8]:
        Y = model.regressor(q, eta_dot, Xdr, Xddr)
        np.testing.assert_allclose(Y, plant.regressor(q, eta_dot, Xdr, Xddr), atol=1e-10)
        ts = model.task_space_dynamics(q, eta_dot)
        expected = ts.M_x @ Xddr + ts.C_x @ Xdr
        np.testing.assert_allclose(Y @ psi, expected, atol=1e-10 * max(1.0, np.abs(expected).max()))


def test_regressor_rank_is_7_and_m_w_hides_behind_I_w(plant, robot, states):
    """Over any motion Y has rank 7: the wheels enter only through I_w + r^2 m_w.

    A wheel's centre moves at r theta_dot, so its energy is 1/2 (I_w + r^2 m_w) theta_dot^2: the
    column of m_w is r^2 times that of I_w, and the null direction of the stacked Y is
    (e_{m_w} - r^2 e_{I_w}) / norm. Theorem 3's Psi_hat -> Psi therefore cannot hold.
    """
    r = robot.geometry.r
    i_mw, i_Iw = PSI_NAMES.index("m_w"), PSI_NAMES.index("I_w")
    Ys = [plant.regressor(*sample) for sample in regressor_samples(plant, states, seed=6, per_state=3)]
    stacked = np.vstack(Ys)
    np.testing.assert_allclose(stacked[:, i_mw], r**2 * stacked[:, i_Iw], atol=1e-14)
    normalized = stacked / np.linalg.norm(stacked, axis=0)
    _, sv, Vt = np.linalg.svd(normalized)
    assert sv[6] > 1e-3, f"expected 7 independent directions, singular values {sv}"
    assert sv[7] < 1e-12, f"expected an exact null direction, singular values {sv}"
    # Back to Psi coordinates: the null vector of stacked is Vt[-1] / column norms.
    null = Vt[-1] / np.linalg.norm(stacked, axis=0)
    null /= np.linalg.norm(null)
    expected = np.zeros(8)
    expected[i_mw], expected[i_Iw] = 1.0, -(r**2)
    expected /= np.linalg.norm(expected)
    assert abs(null @ expected) == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(stacked @ expected, 0.0, atol=1e-14)


# -- energy ---------------------------------------------------------------------------------------
def test_power_balance_pointwise(plant, robot, states):
    """dE/dt = eta_dot^T M_c eta_ddot + 1/2 eta_dot^T M_c_dot eta_dot = eta_dot^T tau + (J eta_dot)^T F.

    With tau = F = 0 the power is zero: the constraint forces A^T lambda do no work.
    """
    g = robot.geometry
    rng = np.random.default_rng(8)
    for q, eta_dot in states:
        q_dot = nullspace_basis(q, g) @ eta_dot
        M_c = plant.reduced_dynamics(q, eta_dot).M_c
        M_c_dot = central_difference(lambda x: plant.reduced_dynamics(x, ZERO4).M_c, q, q_dot)
        J = plant.extended_jacobian(q)[:2]
        for tau, F in ((np.zeros(4), np.zeros(2)), (rng.normal(0, 5, 4), rng.normal(0, 30, 2))):
            eta_ddot = plant.forward_dynamics(q, eta_dot, tau, F)
            power = eta_dot @ M_c @ eta_ddot + 0.5 * eta_dot @ M_c_dot @ eta_dot
            assert power == pytest.approx(eta_dot @ tau + (J @ eta_dot) @ F, abs=1e-7)


def test_kinetic_energy_is_half_q_dot_M_q_dot(plant, robot, states):
    g = robot.geometry
    for q, eta_dot in states:
        q_dot = nullspace_basis(q, g) @ eta_dot
        expected = 0.5 * q_dot @ plant.inertia_matrix(q) @ q_dot
        assert plant.kinetic_energy(q, eta_dot) == pytest.approx(expected, rel=1e-14)
