"""What several lessons share: a start pose on the reference, error norms, and the verdict."""

from __future__ import annotations

import math

import numpy as np

from app.control.references import make_reference
from app.lesson import Verdict
from app.model.robot import load_robot
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation


def q0_on_reference(trajectory: str, elbow: float = -1.0) -> tuple[float, ...]:
    """A rest configuration q(0) with h(q(0)) = X_d(0) (Eq. (19)): the run starts with e(0) = 0.

    The platform faces its desired velocity (the paper's heading, π/2, when X_d(0) is at rest) and
    the elbow bends to the side of `elbow` (the paper's q(0) has θ₂ < 0).
    """
    g = load_robot().geometry
    X, dX, _ = make_reference(trajectory).sample(np.array([0.0]))
    x_ee, y_ee, x_p, y_p = X[0]
    phi = math.atan2(dX[0, 3], dX[0, 2]) if np.hypot(dX[0, 2], dX[0, 3]) > 0 else math.pi / 2
    dx, dy = x_ee - x_p, y_ee - y_p
    c2 = (dx * dx + dy * dy - g.L_1**2 - g.L_2**2) / (2 * g.L_1 * g.L_2)
    if abs(c2) >= 1:
        raise ValueError(f"X_d(0) of {trajectory!r} is out of the arm's reach")
    theta_2 = math.copysign(math.acos(c2), elbow)
    theta_1 = math.atan2(dy, dx) - math.atan2(g.L_2 * math.sin(theta_2), g.L_1 + g.L_2 * math.cos(theta_2)) - phi
    return (x_p - g.L_a * math.cos(phi), y_p - g.L_a * math.sin(phi), phi, 0.0, 0.0, theta_1, theta_2)


def run(scenario: Scenario, **changes: object) -> Recording:
    """Run a scenario (with some fields changed) headless from t = 0."""
    return Simulation(scenario.replace(**changes)).run()


def ee_error(rec: Recording) -> np.ndarray:
    """|e_ee| [m] per row: the end-effector part of e = X_d − X, Eq. (23)."""
    return np.hypot(rec.column("e_x_ee"), rec.column("e_y_ee"))


def platform_error(rec: Recording) -> np.ndarray:
    """|e_p| [m] per row: the platform-point part of e."""
    return np.hypot(rec.column("e_x_p"), rec.column("e_y_p"))


def verdict(measured: dict[str, float], conditions: dict[str, bool], summary: str) -> Verdict:
    """Passed when every named condition holds; the explanation names the ones that failed."""
    failed = [name for name, ok in conditions.items() if not ok]
    if failed:
        return Verdict(False, measured, "not as claimed: " + "; ".join(failed) + ". " + summary)
    return Verdict(True, measured, summary)
