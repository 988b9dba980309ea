"""Shared fixtures: the shipped robot, its plant models, and seeded random states.

Random states keep theta_2 away from 0 and pi, where J_e is singular (see `check_nonsingular`), so
that task-space quantities are well conditioned and tolerances can stay tight.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import settings
from viser_wire import WireSwarm

from app.model.dynamics import DynamicsModel, plant_model
from app.model.parameters import PlantModification, beta_from_model
from app.model.robot import RobotModel, load_robot

# Hypothesis draws the same examples on every run (a green main never turns red by chance);
# HYPOTHESIS_PROFILE=explore draws new ones, to hunt for failures on purpose.
settings.register_profile("deterministic", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))

#: The modified plant the planar kernel is also checked on (payload moves link 2's centre of mass).
MODIFICATION = PlantModification(payload=2.0, scale=1.3)


def random_q(rng: np.random.Generator, margin: float = 0.3) -> np.ndarray:
    """q = [x_c, y_c, phi, theta_r, theta_l, theta_1, theta_2], theta_2 at least margin [rad] from 0 and pi."""
    q = np.concatenate([rng.uniform(-2.0, 2.0, 2), rng.uniform(-np.pi, np.pi, 4)])
    theta_2 = rng.uniform(margin, np.pi - margin) * rng.choice([-1.0, 1.0])
    return np.append(q, theta_2)


def random_eta_dot(rng: np.random.Generator, wheel: float = 5.0, arm: float = 1.5) -> np.ndarray:
    """eta_dot = [theta_r_dot, theta_l_dot, theta_1_dot, theta_2_dot] [rad/s]."""
    return np.concatenate([rng.uniform(-wheel, wheel, 2), rng.uniform(-arm, arm, 2)])


#: Table 2 of the paper in the order of Psi = [m_c, m_w, m_1, m_2, I_c, I_w, I_1, I_2] [kg], [kg m^2].
TABLE_2_PSI = (17.25, 0.159, 2.56, 1.07, 0.297, 0.0002, 0.148, 0.0228)

#: Number of seeded random states every pointwise identity is checked at.
N_STATES = 12
SEED = 20240611


@pytest.fixture(scope="session")
def states() -> list[tuple[np.ndarray, np.ndarray]]:
    """N_STATES seeded (q, eta_dot) pairs, theta_2 at least 0.3 rad from 0 and pi."""
    rng = np.random.default_rng(SEED)
    return [(random_q(rng), random_eta_dot(rng)) for _ in range(N_STATES)]


@pytest.fixture(scope="session")
def table_2_psi() -> np.ndarray:
    """The paper's Psi, typed from Table 2 (independent of the URDF)."""
    return np.array(TABLE_2_PSI)


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return load_robot()


@pytest.fixture(scope="session")
def plant(robot: RobotModel) -> DynamicsModel:
    """The URDF's exact parameters (Table 2)."""
    return plant_model(robot)


@pytest.fixture(scope="session")
def modified_plant(robot: RobotModel) -> DynamicsModel:
    """Payload 2 kg at the end-effector, every mass and inertia scaled by 1.3."""
    return plant_model(robot, MODIFICATION)


@pytest.fixture(scope="session")
def geo(robot: RobotModel) -> np.ndarray:
    """[r, b, d, L_a, L_1, L_2] for the compiled kernels."""
    return robot.geometry.as_array()


@pytest.fixture(scope="session")
def beta(plant: DynamicsModel) -> np.ndarray:
    """Planar parameters of the exact plant."""
    return beta_from_model(plant.model)


@pytest.fixture
def swarm() -> Iterator[WireSwarm]:
    """Raw websocket clients of a running app (tests/viser_wire.py), closed after the test."""
    clients = WireSwarm()
    try:
        yield clients
    finally:
        clients.close()
