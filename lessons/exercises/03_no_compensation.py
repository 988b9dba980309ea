"""Lesson 3 exercise: write the control law (26) without force compensation (F̂ = 0)."""

from __future__ import annotations

from pathlib import Path

from app.grading import Exercise, Graded, agrees_with, gives_way, runs_without_error, tracks
from app.sim.scenario import Scenario

HERE = Path(__file__).resolve().parent
#: Short runs (4 s) keep grading fast; the paper's path without a force, and holding still under it.
PATH_NO_FORCE = Scenario(controller="none", force="none", duration=4.0)
HOLD_PUSHED = Scenario(controller="none", trajectory="hold", force="constant", duration=4.0)

TASK = """Implement Eq. (26) with F̂ = 0: τ_x = M_x Ẍ_r + C_x Ẋ_r + G_x + K s, and τ = J_eᵀ τ_x.
The template computes e, ė, Ẋ_r, Ẍ_r and s (Eqs. (23)-(25)); obs gives M_x, C_x, G_x, K and J_e."""

MODEL_HINT = (
    "Every term of τ_x = M_x Ẍ_r + C_x Ẋ_r + G_x + K s counts: a missing or mistyped term changes τ "
    "although the robot may still roughly track."
)

EXERCISE = Exercise(
    lesson=3,
    slug="no_compensation",
    title="Tracking without force compensation: Eq. (26) with F̂ = 0",
    task=TASK,
    template=HERE / "templates" / "03_no_compensation.py",
    criteria=(
        Graded("runs 4 s without a Python error", 2, runs_without_error(PATH_NO_FORCE, "the paper's path, no force")),
        Graded(
            "tracks the paper's path with no force (|e| <= 5 mm from t = 3 s)",
            3,
            tracks(PATH_NO_FORCE, 3.0, 5e-3, "With the model terms and K s, e decays like e^(-Λt): check s and K s."),
        ),
        Graded(
            "gives way by -F/(ΛK) holding still under F = [50, 20] N (within 2 %)",
            2,
            gives_way(HOLD_PUSHED, 0.02, "At rest s = Λe, so K s balances F only if τ_x has K s and no F̂ term."),
        ),
        Graded(
            "agrees with the built-in law `none` (τ within 1e-6 N m)",
            3,
            agrees_with("none", (PATH_NO_FORCE, HOLD_PUSHED), ("tau_r", "tau_l", "tau_1", "tau_2"), 1e-6, MODEL_HINT),
        ),
    ),
)
