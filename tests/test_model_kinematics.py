"""Kinematics: A(q), S(q), S_dot (Eqs. (2), (7), (9)), the extended task h(q) and J_e (Eqs. (19), (20)).

Every identity is checked at seeded random states. Derivatives are checked against central finite
differences with step H, whose error (~H^2 times a third derivative of order 1) is far below the
tolerances, which in turn are far below what a flipped sign or a wrong length would produce.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from app.errors import SingularJacobianError
from app.model.dynamics import check_nonsingular
from app.model.kinematics import constraint_matrix, nullspace_basis, nullspace_basis_dot

H = 1e-6  # finite-difference step [rad] or [m]
FD_TOL = 1e-8


def central_difference(f, q: np.ndarray, direction: np.ndarray, h: float = H) -> np.ndarray:
    """d/ds f(q + s direction) at s = 0."""
    return (f(q + h * direction) - f(q - h * direction)) / (2.0 * h)


# -- A(q) and S(q) --------------------------------------------------------------------------------
def test_S_is_a_basis_of_the_null_space_of_A(robot, states):
    """A S = 0 and S^T A^T = 0 (Eq. (9)); rank A = 3 and rank S = 4, so S spans the whole null space."""
    g = robot.geometry
    for q, _ in states:
        A, S = constraint_matrix(q, g), nullspace_basis(q, g)
        assert A.shape == (3, 7) and S.shape == (7, 4)
        np.testing.assert_allclose(A @ S, 0.0, atol=1e-15)
        np.testing.assert_allclose(S.T @ A.T, 0.0, atol=1e-15)
        assert np.linalg.matrix_rank(A) == 3
        assert np.linalg.matrix_rank(S) == 4
        np.testing.assert_array_equal(S[3:], np.eye(4))  # eta_dot is the last four q_dot


def test_S_dot_matches_finite_differences(robot, states):
    """S_dot(q, eta_dot) = d/dt S(q(t)) along q_dot = S(q) eta_dot."""
    g = robot.geometry
    for q, eta_dot in states:
        q_dot = nullspace_basis(q, g) @ eta_dot
        fd = central_difference(lambda x: nullspace_basis(x, g), q, q_dot)
        np.testing.assert_allclose(nullspace_basis_dot(q, eta_dot, g), fd, atol=FD_TOL)


def test_wheel_ground_contacts_do_not_slip(robot, states):
    """Independent of A(q): for q_dot = S eta_dot, pinocchio says each wheel's ground contact is at rest.

    The contact point is r below the wheel centre. Its velocity v_centre + omega x (-r e_z) vanishing
    means rolling without slipping *and* no side slip, with the URDF's axes, wheel sides and signs.
    """
    model, g = robot.model, robot.geometry
    data = model.createData()
    for q, eta_dot in states:
        v = robot.to_pin_v(nullspace_basis(q, g) @ eta_dot)
        pin.forwardKinematics(model, data, robot.to_pin_q(q), v)
        for name in ("wheel_right_joint", "wheel_left_joint"):
            jid = model.getJointId(name)
            assert data.oMi[jid].translation[2] == pytest.approx(g.r, abs=1e-15)  # wheel centre at height r
            twist = pin.getVelocity(model, data, jid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            v_contact = twist.linear + np.cross(twist.angular, [0.0, 0.0, -g.r])
            np.testing.assert_allclose(v_contact, 0.0, atol=1e-13, err_msg=name)


def test_wheel_conventions(robot):
    """Right wheel alone forward: the platform moves forward and turns left; opposite spins turn on the spot."""
    g = robot.geometry
    q = np.zeros(7)  # phi = 0: forward is +x
    k = g.r / (2.0 * g.b)
    right = nullspace_basis(q, g) @ np.array([1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(right[:3], [g.r / 2, k * g.d, k], rtol=1e-15)
    # theta_r_dot = -theta_l_dot = 1: the axle midpoint stays put, the CoM (d ahead) circles it.
    spin = nullspace_basis(q, g) @ np.array([1.0, -1.0, 0.0, 0.0])
    np.testing.assert_allclose(spin[:3], [0.0, g.d * 2 * k, 2 * k], atol=1e-17)


# -- h(q) and J_e(q) ------------------------------------------------------------------------------
def paper_h(q: np.ndarray, g) -> np.ndarray:
    """X = h(q) as printed in the Appendix (relative angles): end-effector, then arm base."""
    x, y, phi, _, _, t1, t2 = q
    a1, a2 = phi + t1, phi + t1 + t2
    xa, ya = x + g.L_a * np.cos(phi), y + g.L_a * np.sin(phi)
    return np.array(
        [xa + g.L_1 * np.cos(a1) + g.L_2 * np.cos(a2), ya + g.L_1 * np.sin(a1) + g.L_2 * np.sin(a2), xa, ya]
    )


def paper_J_e(q: np.ndarray, g) -> np.ndarray:
    """The Appendix's J_e, read as the 4 x 4 matrix it is (printed column-wise) in relative angles.

    Rows (x_ee, y_ee, x_a, y_a), columns (theta_r, theta_l, theta_1, theta_2); c = r / (2b).
    """
    phi, a1 = q[2], q[2] + q[5]
    a2 = a1 + q[6]
    c, D, b = g.r / (2 * g.b), g.d + g.L_a, g.b
    s, co = np.sin(phi), np.cos(phi)
    wheels_a = c * np.array([[b * co - D * s, b * co + D * s], [b * s + D * co, b * s - D * co]])
    # The end-effector adds the arm's motion: phi_dot = c (theta_r_dot - theta_l_dot) swings the arm too.
    arm = np.array(
        [
            [-g.L_1 * np.sin(a1) - g.L_2 * np.sin(a2), -g.L_2 * np.sin(a2)],
            [g.L_1 * np.cos(a1) + g.L_2 * np.cos(a2), g.L_2 * np.cos(a2)],
        ]
    )
    wheels_ee = wheels_a + c * np.outer(arm[:, 0], [1.0, -1.0])
    J = np.zeros((4, 4))
    J[:2, :2], J[:2, 2:], J[2:, :2] = wheels_ee, arm, wheels_a
    return J


def test_extended_task_is_the_appendix_h(plant, robot, states):
    for q, _ in states:
        np.testing.assert_allclose(plant.extended_task(q), paper_h(q, robot.geometry), atol=1e-14)


def test_J_e_matches_finite_differences_of_h_along_S(plant, robot, states):
    """Column j of J_e is dh/dq S_j (Eq. (20))."""
    g = robot.geometry
    for q, _ in states:
        S = nullspace_basis(q, g)
        fd = np.column_stack([central_difference(plant.extended_task, q, S[:, j]) for j in range(4)])
        J_e = plant.extended_jacobian(q)
        np.testing.assert_allclose(J_e, fd, atol=FD_TOL)
        np.testing.assert_allclose(J_e, paper_J_e(q, g), atol=1e-14)


def test_J_e_dot_matches_finite_differences(plant, robot, states):
    """J_e_dot(q, eta_dot) = d/dt J_e(q(t)) along q_dot = S eta_dot."""
    g = robot.geometry
    for q, eta_dot in states:
        q_dot = nullspace_basis(q, g) @ eta_dot
        fd = central_difference(plant.extended_jacobian, q, q_dot)
        np.testing.assert_allclose(plant.extended_jacobian_dot(q, eta_dot), fd, atol=FD_TOL)


def test_det_J_e_is_proportional_to_sin_theta_2(plant, robot, states):
    """det J_e = -(r^2 / 2b) (d + L_a) L_1 L_2 sin(theta_2): singular when stretched or folded."""
    g = robot.geometry
    k = g.r**2 / (2 * g.b) * (g.d + g.L_a) * g.L_1 * g.L_2
    for q, _ in states:
        assert np.linalg.det(plant.extended_jacobian(q)) == pytest.approx(-k * np.sin(q[6]), rel=1e-12)


def test_force_matrix_is_the_transposed_end_effector_jacobian(plant, robot, states):
    """E(q) = (d p_ee / d q)^T (7 x 2), and E_c = S^T E equals J^T, J the first two rows of J_e."""
    g = robot.geometry
    for q, _ in states:
        E = plant.force_matrix(q)
        fd = np.column_stack([central_difference(lambda x: plant.extended_task(x)[:2], q, e) for e in np.eye(7)])
        np.testing.assert_allclose(E, fd.T, atol=FD_TOL)
        J = plant.extended_jacobian(q)[:2]
        np.testing.assert_allclose(nullspace_basis(q, g).T @ E, J.T, atol=1e-14)


# -- singular poses -------------------------------------------------------------------------------
@pytest.mark.parametrize(("theta_2", "pose"), [(0.0, "stretched"), (np.pi, "folded"), (-np.pi, "folded")])
def test_singular_pose_is_refused_with_a_teaching_message(plant, theta_2, pose):
    q = np.array([0.1, -0.2, 0.5, 0.0, 0.0, 0.7, theta_2])
    for call in (
        lambda: check_nonsingular(q),
        lambda: plant.task_space_dynamics(q, np.zeros(4)),
        lambda: plant.regressor(q, np.zeros(4), np.zeros(4), np.zeros(4)),
    ):
        with pytest.raises(SingularJacobianError) as info:
            call()
        message = str(info.value)
        assert "theta_2" in message and pose in message


def test_regular_pose_passes_the_singularity_check(states):
    for q, _ in states:
        check_nonsingular(q)
