"""The paper's dynamics, Eqs. (13), (14), (19)-(22) and Property 6, computed with pinocchio.

This is the readable, general reference. The compiled closed form in `app.model.planar` is what the
simulation runs; the tests hold the two together at random states.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from app.errors import SingularJacobianError
from app.model.kinematics import nullspace_basis, nullspace_basis_dot
from app.model.parameters import PlantModification, model_with_psi, psi_to_beta
from app.model.robot import INERTIAL_JOINTS, RobotModel

#: |sin(theta_2)| below which J_e is treated as singular (the arm stretched or folded).
SINGULAR_SIN_THETA2 = 1e-3
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ReducedDynamics(NamedTuple):
    """Eq. (14): M_c eta_ddot + C_c eta_dot + G_c = B_c tau + E_c F."""

    M_c: np.ndarray
    C_c: np.ndarray
    G_c: np.ndarray
    B_c: np.ndarray
    E_c: np.ndarray


class TaskSpaceDynamics(NamedTuple):
    """Eq. (22): M_x X_ddot + C_x X_dot + G_x = B_x tau + E_x F."""

    M_x: np.ndarray
    C_x: np.ndarray
    G_x: np.ndarray
    B_x: np.ndarray
    E_x: np.ndarray


def check_nonsingular(q: np.ndarray) -> None:
    """Raise SingularJacobianError when det J_e ~ (d + L_a) L_1 L_2 sin(theta_2) vanishes."""
    s2 = np.sin(q[6])
    if abs(s2) < SINGULAR_SIN_THETA2:
        pose = "stretched (theta_2 near 0)" if np.cos(q[6]) > 0 else "folded (theta_2 near pi)"
        raise SingularJacobianError(
            f"J_e is singular at theta_2 = {q[6]:.4f} rad: the arm is {pose}, so the end-effector "
            f"cannot move along the arm; |sin(theta_2)| = {abs(s2):.2e} < {SINGULAR_SIN_THETA2:g}"
        )


class DynamicsModel:
    """Mobile-manipulator dynamics for one set of inertial parameters (a plant or a belief)."""

    def __init__(self, robot: RobotModel, model: pin.Model) -> None:
        self.robot = robot
        self.geometry = robot.geometry
        self.model = model
        self.data = model.createData()

    # -- Eq. (13): the constrained Lagrangian model in q -------------------------------------
    def _pin(self, q: np.ndarray, q_dot: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        v = np.zeros(self.model.nv) if q_dot is None else self.robot.to_pin_v(q_dot)
        return self.robot.to_pin_q(q), v

    def inertia_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) (7 x 7), symmetric positive definite (Property 1)."""
        q_pin, _ = self._pin(q)
        M = pin.crba(self.model, self.data, q_pin)
        M = np.triu(M) + np.triu(M, 1).T
        return self.robot.from_pin_matrix(M)

    def coriolis_matrix(self, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        """C(q, q_dot) (7 x 7) from Christoffel symbols, so M_dot - 2C is skew (Property 2)."""
        q_pin, v = self._pin(q, q_dot)
        return self.robot.from_pin_matrix(pin.computeCoriolisMatrix(self.model, self.data, q_pin, v).copy())

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) (7,): zero for this planar robot, kept because Eq. (13) has it."""
        q_pin, _ = self._pin(q)
        return self.robot.from_pin_vector(pin.computeGeneralizedGravity(self.model, self.data, q_pin).copy())

    def input_matrix(self) -> np.ndarray:
        """B (7 x 4): the four motors drive theta_r, theta_l, theta_1, theta_2."""
        B = np.zeros((7, 4))
        B[3:, :] = np.eye(4)
        return B

    def force_matrix(self, q: np.ndarray) -> np.ndarray:
        """E(q) (7 x 2) = (d p_ee / d q)^T: the generalized force of an end-effector force."""
        q_pin, _ = self._pin(q)
        pin.computeJointJacobians(self.model, self.data, q_pin)
        pin.updateFramePlacements(self.model, self.data)
        J = pin.getFrameJacobian(self.model, self.data, self.robot.ee_frame_id, _LWA)
        return J[:2, list(self.robot.idx_v)].T.copy()

    # -- Eq. (14): the reduced model in eta ----------------------------------------------------
    def reduced_dynamics(self, q: np.ndarray, eta_dot: np.ndarray) -> ReducedDynamics:
        """M_c, C_c, G_c, B_c, E_c of Eq. (14) at (q, eta_dot)."""
        S = nullspace_basis(q, self.geometry)
        S_dot = nullspace_basis_dot(q, eta_dot, self.geometry)
        M = self.inertia_matrix(q)
        C = self.coriolis_matrix(q, S @ eta_dot)
        return ReducedDynamics(
            M_c=S.T @ M @ S,
            C_c=S.T @ (C @ S + M @ S_dot),
            G_c=S.T @ self.gravity(q),
            B_c=S.T @ self.input_matrix(),
            E_c=S.T @ self.force_matrix(q),
        )

    # -- Eqs. (19)-(21): the extended task ---------------------------------------------------
    def extended_task(self, q: np.ndarray) -> np.ndarray:
        """X = h(q) = [x_ee, y_ee, x_p, y_p], Eq. (19); (x_p, y_p) is the arm's base point."""
        q_pin, _ = self._pin(q)
        pin.framesForwardKinematics(self.model, self.data, q_pin)
        p_ee = self.data.oMf[self.robot.ee_frame_id].translation
        p_a = self.data.oMf[self.robot.arm_base_frame_id].translation
        return np.array([p_ee[0], p_ee[1], p_a[0], p_a[1]])

    def _frame_jacobians(self, q: np.ndarray, q_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """d h / d q (4 x 7) and its time derivative, in the paper's coordinates."""
        q_pin, v = self._pin(q, q_dot)
        pin.computeJointJacobians(self.model, self.data, q_pin)
        pin.computeJointJacobiansTimeVariation(self.model, self.data, q_pin, v)
        pin.updateFramePlacements(self.model, self.data)
        iv = list(self.robot.idx_v)
        rows_J, rows_dJ = [], []
        for fid in (self.robot.ee_frame_id, self.robot.arm_base_frame_id):
            rows_J.append(pin.getFrameJacobian(self.model, self.data, fid, _LWA)[:2, iv])
            rows_dJ.append(pin.getFrameJacobianTimeVariation(self.model, self.data, fid, _LWA)[:2, iv])
        return np.vstack(rows_J), np.vstack(rows_dJ)

    def extended_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J_e(q) (4 x 4) with X_dot = J_e eta_dot, Eq. (20)."""
        H, _ = self._frame_jacobians(q, np.zeros(7))
        return H @ nullspace_basis(q, self.geometry)

    def extended_jacobian_dot(self, q: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
        """J_e_dot(q, eta_dot) (4 x 4) = H_dot S + H S_dot."""
        S = nullspace_basis(q, self.geometry)
        H, H_dot = self._frame_jacobians(q, S @ eta_dot)
        return H_dot @ S + H @ nullspace_basis_dot(q, eta_dot, self.geometry)

    # -- Eq. (22): task-space dynamics -------------------------------------------------------
    def task_space_dynamics(self, q: np.ndarray, eta_dot: np.ndarray) -> TaskSpaceDynamics:
        """M_x, C_x, G_x, B_x, E_x of Eq. (22); raises SingularJacobianError at theta_2 = 0, pi."""
        check_nonsingular(q)
        red = self.reduced_dynamics(q, eta_dot)
        J_e = self.extended_jacobian(q)
        J_inv = np.linalg.inv(J_e)
        J_dot = self.extended_jacobian_dot(q, eta_dot)
        return TaskSpaceDynamics(
            M_x=J_inv.T @ red.M_c @ J_inv,
            C_x=J_inv.T @ (red.C_c - red.M_c @ J_inv @ J_dot) @ J_inv,
            G_x=J_inv.T @ red.G_c,
            B_x=J_inv.T @ red.B_c,
            E_x=J_inv.T @ red.E_c,
        )

    # -- Property 6: the regressor ------------------------------------------------------------
    def _joint_regressor(
        self, q: np.ndarray, q_dot: np.ndarray, q_dot_r: np.ndarray, q_ddot_r: np.ndarray
    ) -> np.ndarray:
        """Y_q with Y_q pi = M q_ddot_r + C(q, q_dot) q_dot_r + G over pinocchio's body parameters."""
        q_pin = self.robot.to_pin_q(q)
        zero = np.zeros(self.model.nv)
        to_v = self.robot.to_pin_v
        reg = pin.computeJointTorqueRegressor(self.model, self.data, q_pin, zero, to_v(q_ddot_r)).copy()
        # C(q, v) w is symmetric in (v, w): C(q, v) w = [n(v + w) - n(v - w)] / 4 with gravity cancelled.
        plus = pin.computeJointTorqueRegressor(self.model, self.data, q_pin, to_v(q_dot + q_dot_r), zero).copy()
        minus = pin.computeJointTorqueRegressor(self.model, self.data, q_pin, to_v(q_dot - q_dot_r), zero).copy()
        Y = reg + 0.25 * (plus - minus)
        cols = [10 * (self.model.getJointId(j) - 1) for j in INERTIAL_JOINTS]
        return self.robot.from_pin_vector(Y)[:, np.concatenate([np.arange(c, c + 10) for c in cols])]

    def regressor(self, q: np.ndarray, eta_dot: np.ndarray, X_dot_r: np.ndarray, X_ddot_r: np.ndarray) -> np.ndarray:
        """Y(q, q_dot, X_dot_r, X_ddot_r) (4 x 8) with Y Psi = M_x X_ddot_r + C_x X_dot_r + G_x."""
        check_nonsingular(q)
        S = nullspace_basis(q, self.geometry)
        J_e = self.extended_jacobian(q)
        eta_dot_r = np.linalg.solve(J_e, X_dot_r)
        eta_ddot_r = np.linalg.solve(J_e, X_ddot_r - self.extended_jacobian_dot(q, eta_dot) @ eta_dot_r)
        q_dot_r = S @ eta_dot_r
        q_ddot_r = S @ eta_ddot_r + nullspace_basis_dot(q, eta_dot, self.geometry) @ eta_dot_r
        Y_bodies = self._joint_regressor(q, S @ eta_dot, q_dot_r, q_ddot_r)
        Y_q = Y_bodies @ _body_parameters_of_psi(self.geometry.L_c1, self.geometry.L_c2)
        return np.linalg.solve(J_e.T, S.T @ Y_q)

    # -- forward dynamics of the plant ---------------------------------------------------------
    def forward_dynamics(self, q: np.ndarray, eta_dot: np.ndarray, tau: np.ndarray, F: np.ndarray) -> np.ndarray:
        """eta_ddot from Eq. (14) for motor torques tau (4,) [N m] and end-effector force F (2,) [N]."""
        red = self.reduced_dynamics(q, eta_dot)
        rhs = red.B_c @ tau + red.E_c @ F - red.C_c @ eta_dot - red.G_c
        return np.linalg.solve(red.M_c, rhs)

    def kinetic_energy(self, q: np.ndarray, eta_dot: np.ndarray) -> float:
        """1/2 eta_dot^T M_c eta_dot [J]."""
        S = nullspace_basis(q, self.geometry)
        return float(0.5 * eta_dot @ (S.T @ self.inertia_matrix(q) @ S) @ eta_dot)


def _body_parameters_of_psi(L_c1: float, L_c2: float) -> np.ndarray:
    """(50, 8) map from Psi to pinocchio's 10 parameters of each inertial body (INERTIAL_JOINTS order).

    pinocchio's parameters are [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz] with the
    inertia about the joint frame's origin; it is built from psi_to_beta so both maps agree.
    """
    beta = psi_to_beta(L_c1, L_c2)  # rows: m_c, I_c, m_w, I_w, m_1, h_1, J_1, m_2, h_2, J_2
    P = np.zeros((50, 8))
    P[0], P[9] = beta[0], beta[1]  # platform: m, I_zz
    for k in (1, 2):  # both wheels: m, I_yy (spin axis)
        P[10 * k], P[10 * k + 6] = beta[2], beta[3]
    for k, (m, h, J) in ((3, (4, 5, 6)), (4, (7, 8, 9))):  # links: m, m c_x, I_zz about joint
        P[10 * k], P[10 * k + 1], P[10 * k + 9] = beta[m], beta[h], beta[J]
    return P


def plant_model(robot: RobotModel, modification: PlantModification | None = None) -> DynamicsModel:
    """The plant: the URDF's true parameters, optionally modified (payload, scale)."""
    return DynamicsModel(robot, (modification or PlantModification()).apply(robot))


def controller_model(robot: RobotModel, psi: np.ndarray) -> DynamicsModel:
    """A controller's model: the robot's kinematics with the controller's own Psi."""
    return DynamicsModel(robot, model_with_psi(robot, psi))
