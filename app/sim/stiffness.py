"""How stiff the closed loop is for a fixed-step RK4: the fastest rate the gains set, against RK4's limit.

Along s = 0 the task-space loop (22) + (26) is M_x ṡ = −K s + M_x-weighted terms; with the force
estimator (34) it gains F̃ and becomes m s̈ + K ṡ + s/K_f = 0 per axis. Its fastest decay rate is a
root of m λ² + K λ + 1/K_f (K/m without the estimator) for the lightest effective mass m, the
smallest eigenvalue of M_x. RK4 is stable on y' = −λy only while |λ|·dt < 2.785, and roughly so for
the lightly damped complex pair a small K_f gives: beyond that the simulation, not the law, blows up
(lesson 8).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.model.dynamics import plant_model
from app.model.parameters import PlantModification
from app.model.robot import RobotModel

#: RK4's stability limit on the negative real axis: y' = −λy is stable while λ·dt < 2.785.
RK4_REAL_LIMIT = 2.785


@dataclass(frozen=True)
class Stiffness:
    """The closed loop's fastest rate at one state, and which gain sets it."""

    rate: float  #: fastest |λ| of m λ² + K λ + 1/K_f (K/m without the estimator) [1/s]
    by_kf: bool  #: the estimator's sqrt(1/(m K_f)) is what makes it fast (else K/m)

    def step_ratio(self, dt: float) -> float:
        """rate·dt over RK4's limit: above 1 RK4 cannot follow the loop at this dt."""
        return self.rate * dt / RK4_REAL_LIMIT


def smallest_task_inertia(robot: RobotModel, modification: PlantModification, q: np.ndarray) -> float:
    """The smallest eigenvalue of the plant's task-space inertia M_x(q) of Eq. (22) [kg]."""
    M_x = plant_model(robot, modification).task_space_dynamics(np.asarray(q, dtype=float), np.zeros(4)).M_x
    return float(np.linalg.eigvalsh(M_x)[0])


def rk4_gain_limit(m_min: float, dt: float) -> float:
    """The K at which RK4 stops resolving ṡ = −(K/m) s: 2.785 m/dt [N s/m]."""
    return RK4_REAL_LIMIT * m_min / dt


def closed_loop_stiffness(m_min: float, K: float, Kf: float | None) -> Stiffness:
    """The fastest rate of m s̈ + K ṡ + s/K_f = 0 (Kf None: ṡ = −(K/m) s)."""
    if Kf is None:
        return Stiffness(K / m_min, by_kf=False)
    rate = float(np.max(np.abs(np.roots([m_min, K, 1.0 / Kf]))))
    return Stiffness(rate, by_kf=1.0 / np.sqrt(m_min * Kf) > K / m_min)
