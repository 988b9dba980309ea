"""Lesson 5 exercise: sensorless force estimation, Theorem 2 (Eqs. (33)-(34))."""

from __future__ import annotations

from pathlib import Path

from app.grading import Exercise, Graded, agrees_with, estimates_force, runs_without_error, tracks
from app.sim.scenario import Scenario

HERE = Path(__file__).resolve().parent
#: The paper's scenario, 4 s: the built-in estimate is within 1 N of F after 1.9 s.
PUSHED = Scenario(controller="estimated", duration=4.0)

TASK = """Implement Theorem 2: the law (33), τ_x = M_x Ẍ_r + C_x Ẋ_r + G_x + K s − E_x F̂, and the
estimator (34), dF̂/dt = −K_f⁻¹ E_xᵀ s. F̂ is the controller's state (n_states = 2): return
state_dot = dF̂/dt and F_hat = F̂ for the plots."""

SIGN_HINT = (
    "F̂ must move as dF̂/dt = −K_f⁻¹ E_xᵀ s (Eq. (34)): with the opposite sign it runs away from F; "
    "and τ_x must subtract E_x F̂ (Eq. (33))."
)

EXERCISE = Exercise(
    lesson=5,
    slug="force_estimation",
    title="Sensorless force estimation: Theorem 2",
    task=TASK,
    template=HERE / "templates" / "05_force_estimation.py",
    criteria=(
        Graded("runs 4 s without a Python error", 1, runs_without_error(PUSHED, "the paper's scenario")),
        Graded("F̂ within 1 N of F = [50, 20] N by 3 s", 3, estimates_force(PUSHED, 3.0, 1.0, SIGN_HINT)),
        Graded(
            "tracks under the force (|e| <= 5 mm from t = 3 s)",
            2,
            tracks(PUSHED, 3.0, 5e-3, "Tracking needs F̂ ≈ F: the force is only rejected through − E_x F̂."),
        ),
        Graded(
            "agrees with the built-in `estimated` (τ and F̂ within 1e-6)",
            4,
            agrees_with(
                "estimated",
                (PUSHED,),
                ("tau_r", "tau_l", "tau_1", "tau_2", "f_x_hat", "f_y_hat"),
                1e-6,
                "Compare each term with Eqs. (33)-(34) and check F_hat is the state you integrate.",
            ),
        ),
    ),
)
