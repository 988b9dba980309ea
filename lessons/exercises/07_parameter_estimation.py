"""Lesson 7 exercise: force and parameter estimation, Theorem 3 (Eqs. (43)-(45))."""

from __future__ import annotations

from pathlib import Path

from app.grading import Exercise, Graded, agrees_with, estimates_force, runs_without_error, tracks
from app.sim.scenario import Scenario

HERE = Path(__file__).resolve().parent
#: The paper's scenario (Ψ̂(0) = 0), 4 s: the built-in F̂ is within 1 N of F after 2 s.
PUSHED = Scenario(controller="adaptive", duration=4.0)
PSI_COLUMNS = ("m_c_hat", "m_w_hat", "m_1_hat", "m_2_hat", "I_c_hat", "I_w_hat", "I_1_hat", "I_2_hat")

TASK = """Implement Theorem 3: τ_x = Y Ψ̂ + K s − E_x F̂ (43) with Y = obs.regressor(Ẋ_r, Ẍ_r),
dF̂/dt = −K_f⁻¹ E_xᵀ s (44) and dΨ̂/dt = K_u⁻¹ Yᵀ s (45). The state is [F̂ (2), Ψ̂ (8)]
(n_states = 10), Ψ̂(0) = 0 unless the scenario sets psi_hat0; return F_hat and psi_hat too."""

EXERCISE = Exercise(
    lesson=7,
    slug="parameter_estimation",
    title="Force and parameter estimation: Theorem 3",
    task=TASK,
    template=HERE / "templates" / "07_parameter_estimation.py",
    criteria=(
        Graded("runs 4 s without a Python error", 1, runs_without_error(PUSHED, "the paper's scenario")),
        Graded(
            "F̂ within 1 N of F = [50, 20] N by 3 s",
            2,
            estimates_force(PUSHED, 3.0, 1.0, "dF̂/dt = −K_f⁻¹ E_xᵀ s (44), and τ_x subtracts E_x F̂ (43)."),
        ),
        Graded(
            "tracks under the force (|e| <= 5 mm from t = 3 s)",
            2,
            tracks(PUSHED, 3.0, 5e-3, "τ_x = Y Ψ̂ + K s − E_x F̂ (43) with Y at (Ẋ_r, Ẍ_r), not at (Ẋ, Ẍ)."),
        ),
        Graded(
            "Ψ̂ adapts as Eq. (45) (within 1e-6 of the built-in `adaptive`)",
            2,
            agrees_with(
                "adaptive", (PUSHED,), PSI_COLUMNS, 1e-6, "dΨ̂/dt = K_u⁻¹ Yᵀ s (45): check the sign and the K_u⁻¹."
            ),
        ),
        Graded(
            "agrees with the built-in `adaptive` (τ and F̂ within 1e-6)",
            3,
            agrees_with(
                "adaptive",
                (PUSHED,),
                ("tau_r", "tau_l", "tau_1", "tau_2", "f_x_hat", "f_y_hat"),
                1e-6,
                "Compare each term with Eqs. (43)-(44); the state is [F̂, Ψ̂] in that order.",
            ),
        ),
    ),
)
