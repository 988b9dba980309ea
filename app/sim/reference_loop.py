"""The closed loop written term by term with the pinocchio model, as the paper prints it.

Slow (pinocchio + numpy on 4x4 arrays) and readable: the compiled kernel of `app.sim.closed_loop`
is tested against it, and the benchmark quotes both.
"""

from __future__ import annotations

import numpy as np

from app.control.controllers import ForceSource, controller_spec
from app.control.references import make_reference
from app.model.dynamics import DynamicsModel, controller_model, plant_model
from app.model.kinematics import nullspace_basis
from app.model.parameters import PlantModification, psi_from_model
from app.model.robot import RobotModel, load_robot
from app.sim.forces import make_force
from app.sim.scenario import Scenario


class ReferenceLoop:
    """y_dot = f(t, y) of the closed loop for one Scenario, from Eqs. (14), (22)-(26), (33)-(45)."""

    def __init__(self, scenario: Scenario, robot: RobotModel | None = None) -> None:
        self.robot = robot or load_robot()
        self.scenario = scenario
        self.spec = controller_spec(scenario.controller)
        self.gains = scenario.gains()
        self.plant: DynamicsModel = plant_model(self.robot, PlantModification(scenario.payload, scenario.param_scale))
        self.nominal: DynamicsModel = controller_model(self.robot, psi_from_model(self.robot.model))
        self.reference = make_reference(scenario.trajectory)
        self.force = make_force(scenario)

    def control(self, t: float, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """tau (4,), F_hat_dot (2,), Psi_hat_dot (8,) at time t and state y."""
        q, eta_dot, F_hat, psi_hat = y[:7], y[7:11], y[11:13], y[13:21]
        g = self.gains
        Xd, Xd_dot, Xd_ddot = (a[0] for a in self.reference.sample(np.array([t])))
        X = self.nominal.extended_task(q)
        J_e = self.nominal.extended_jacobian(q)
        e, e_dot = Xd - X, Xd_dot - J_e @ eta_dot  # (23)
        X_dot_r, X_ddot_r = Xd_dot + g.lam * e, Xd_ddot + g.lam * e_dot  # (24)
        s = X_dot_r - J_e @ eta_dot  # (25)
        if self.spec.force_source == ForceSource.SENSOR:
            F_used = self.force.sample(np.array([t]))[0] + np.asarray(self.scenario.sensor_bias)
        elif self.spec.force_source == ForceSource.ESTIMATE:
            F_used = F_hat
        else:
            F_used = np.zeros(2)
        task = self.nominal.task_space_dynamics(q, eta_dot)
        if self.spec.adapts_parameters:
            Y = self.nominal.regressor(q, eta_dot, X_dot_r, X_ddot_r)
            tau_x = Y @ psi_hat + g.K * s - task.E_x @ F_used  # (43)
            psi_hat_dot = (Y.T @ s) / g.Ku  # (45)
        else:
            tau_x = task.M_x @ X_ddot_r + task.C_x @ X_dot_r + task.G_x + g.K * s - task.E_x @ F_used  # (26), (33)
            psi_hat_dot = np.zeros(8)
        F_hat_dot = -(task.E_x.T @ s) / g.Kf if self.spec.force_source == ForceSource.ESTIMATE else np.zeros(2)
        tau = np.linalg.solve(task.B_x, tau_x)  # tau_x = B_x tau
        return tau, F_hat_dot, psi_hat_dot

    def lyapunov(self, t: float, y: np.ndarray) -> float:
        """V of (28), (36) or (47) with the plant's true M_x, F and Psi (a diagnostic)."""
        q, eta_dot, F_hat, psi_hat = y[:7], y[7:11], y[11:13], y[13:21]
        g = self.gains
        Xd, Xd_dot, _ = (a[0] for a in self.reference.sample(np.array([t])))
        J_e = self.plant.extended_jacobian(q)
        e = Xd - self.plant.extended_task(q)
        s = Xd_dot - J_e @ eta_dot + g.lam * e
        V = 0.5 * s @ self.plant.task_space_dynamics(q, eta_dot).M_x @ s + e @ (g.lam * g.K * e)  # (28)
        if self.spec.force_source == ForceSource.ESTIMATE:
            F_tilde = self.force.sample(np.array([t]))[0] - F_hat
            V += 0.5 * F_tilde @ (g.Kf * F_tilde)  # (36)
        if self.spec.adapts_parameters:
            psi_tilde = psi_from_model(self.robot.model) * self.scenario.param_scale - psi_hat
            V += 0.5 * psi_tilde @ (g.Ku * psi_tilde)  # (47)
        return float(V)

    def derivative(self, t: float, y: np.ndarray) -> np.ndarray:
        """y_dot: q_dot = S eta_dot (7), eta_ddot from (14), and the adaptation laws."""
        tau, F_hat_dot, psi_hat_dot = self.control(t, y)
        q, eta_dot = y[:7], y[7:11]
        F = self.force.sample(np.array([t]))[0]
        eta_ddot = self.plant.forward_dynamics(q, eta_dot, tau, F)
        return np.concatenate([nullspace_basis(q, self.robot.geometry) @ eta_dot, eta_ddot, F_hat_dot, psi_hat_dot])
