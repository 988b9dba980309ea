"""The paper's parameter vector Psi, its map to the URDF's inertias, and plant modifications.

Two parameter vectors appear in mm-lab:

* Psi = [m_c, m_w, m_1, m_2, I_c, I_w, I_1, I_2] (Appendix): what the adaptive controller of
  Theorem 3 estimates. Inertias are about each body's centre of mass.
* beta = [m_c, I_c, m_w, I_w, m_1, h_1, J_1, m_2, h_2, J_2]: the *planar* inertial parameters the
  dynamics are linear in, read directly from the URDF. h_i = m_i * L_ci is link i's first moment
  and J_i = I_i + m_i * L_ci^2 its inertia about its joint. beta can describe bodies Psi cannot
  (a payload moves link 2's centre of mass), which is why the plant uses beta.

With the link centres of mass fixed, beta = Pi @ Psi for a constant matrix Pi (`psi_to_beta`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from app.model.robot import RobotModel

PSI_NAMES: tuple[str, ...] = ("m_c", "m_w", "m_1", "m_2", "I_c", "I_w", "I_1", "I_2")
PSI_UNITS: tuple[str, ...] = ("kg", "kg", "kg", "kg", "kg m^2", "kg m^2", "kg m^2", "kg m^2")


def psi_to_beta(L_c1: float, L_c2: float) -> np.ndarray:
    """The constant (10, 8) matrix Pi with beta = Pi @ Psi for centres of mass at L_c1, L_c2."""
    pi = np.zeros((10, 8))
    pi[0, 0] = 1.0  # m_c
    pi[1, 4] = 1.0  # I_c
    pi[2, 1] = 1.0  # m_w
    pi[3, 5] = 1.0  # I_w
    pi[4, 2], pi[5, 2], pi[6, 2], pi[6, 6] = 1.0, L_c1, L_c1**2, 1.0  # m_1, h_1, J_1
    pi[7, 3], pi[8, 3], pi[9, 3], pi[9, 7] = 1.0, L_c2, L_c2**2, 1.0  # m_2, h_2, J_2
    return pi


def _body(model: pin.Model, joint: str) -> pin.Inertia:
    return model.inertias[model.getJointId(joint)]


def psi_from_model(model: pin.Model) -> np.ndarray:
    """Psi read off a pinocchio model's body inertias (Table 2 for the shipped URDF)."""
    plat, wr = _body(model, "base_yaw"), _body(model, "wheel_right_joint")
    l1, l2 = _body(model, "arm_joint_1"), _body(model, "arm_joint_2")
    return np.array(
        [
            plat.mass,
            wr.mass,
            l1.mass,
            l2.mass,
            plat.inertia[2, 2],
            wr.inertia[1, 1],
            l1.inertia[2, 2],
            l2.inertia[2, 2],
        ]
    )


def beta_from_model(model: pin.Model) -> np.ndarray:
    """Planar parameters beta of a pinocchio model (any payload included)."""
    plat, wr = _body(model, "base_yaw"), _body(model, "wheel_right_joint")

    def link(joint: str) -> tuple[float, float, float]:
        body = _body(model, joint)
        m, c = body.mass, np.asarray(body.lever)
        return m, m * c[0], body.inertia[2, 2] + m * (c[0] ** 2 + c[1] ** 2)

    return np.array(
        [plat.mass, plat.inertia[2, 2], wr.mass, wr.inertia[1, 1], *link("arm_joint_1"), *link("arm_joint_2")]
    )


def _planar_inertia(mass: float, lever: np.ndarray, izz: float, iyy: float = 0.0) -> pin.Inertia:
    return pin.Inertia(mass, lever, np.diag([0.0, iyy, izz]))


def model_with_psi(robot: RobotModel, psi: np.ndarray) -> pin.Model:
    """A copy of the robot's pinocchio model whose bodies carry the parameters Psi."""
    m_c, m_w, m_1, m_2, I_c, I_w, I_1, I_2 = (float(v) for v in psi)
    g = robot.geometry
    model = robot.model.copy()
    model.inertias[model.getJointId("base_yaw")] = _planar_inertia(m_c, np.zeros(3), I_c)
    for wheel in ("wheel_right_joint", "wheel_left_joint"):
        model.inertias[model.getJointId(wheel)] = _planar_inertia(m_w, np.zeros(3), 0.0, I_w)
    model.inertias[model.getJointId("arm_joint_1")] = _planar_inertia(m_1, np.array([g.L_c1, 0, 0]), I_1)
    model.inertias[model.getJointId("arm_joint_2")] = _planar_inertia(m_2, np.array([g.L_c2, 0, 0]), I_2)
    return model


@dataclass(frozen=True)
class PlantModification:
    """What makes the real robot differ from its URDF; the controller is never told.

    Attributes:
        payload: point mass [kg] held at the end-effector (on link 2, L_2 from joint 2).
        scale: factor applied to every mass and inertia of the URDF (1 = exact).
    """

    payload: float = 0.0
    scale: float = 1.0

    def apply(self, robot: RobotModel) -> pin.Model:
        """A copy of the robot's pinocchio model with this modification."""
        if self.payload < 0 or self.scale <= 0:
            raise ValueError(f"payload must be >= 0 and scale > 0, got {self.payload}, {self.scale}")
        model = robot.model.copy()
        for jid in range(1, model.njoints):
            body = model.inertias[jid]
            model.inertias[jid] = pin.Inertia(self.scale * body.mass, body.lever, self.scale * body.inertia)
        if self.payload > 0:
            jid = model.getJointId("arm_joint_2")
            point = pin.Inertia(self.payload, np.array([robot.geometry.L_2, 0.0, 0.0]), np.zeros((3, 3)))
            model.inertias[jid] = model.inertias[jid] + point
        return model
