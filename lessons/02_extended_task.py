"""Redundancy and the extended task: the singularity at θ₂ = 0

det J_e along a run, checked against its closed form, and what a stretched arm does to the torques.
Run `python lessons/02_extended_task.py --headless` to check the claim, or without `--headless`
to open the app on this lesson.
"""

from __future__ import annotations

import numpy as np

from app.cli import lesson_main
from app.lesson import Lesson, Verdict
from app.model.robot import load_robot
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from lessons._common import run, verdict

TITLE = "Redundancy and the extended task: the singularity at θ₂ = 0"

TEXT = r"""
The robot has ρ = n − m = 4 free rates η̇ but the task, the end-effector position r = f(q) of
**Eq. (15)**, has only s = 2 coordinates: it is *redundant* by l = ρ − s = 2. Its Jacobian J(q)
of **Eq. (16)** is 2 × 4, so η̇ is not fixed by ṙ. The paper adds p = 2 task variables y = g(q),
**Eq. (17)**: the position of a platform point, the arm's base, L_a ahead of the centre of mass.
The extended task X = [r; y] = h(q), **Eq. (19)**, has as many coordinates as the robot has free
rates, so $\dot X = J_e(q)\,\dot\eta$, **Eq. (20)**, has a square 4 × 4 J_e, and
$\dot\eta = J_e^{-1}\dot X$, **Eq. (21)**. Every
matrix of the task-space dynamics (22) carries J_e⁻¹ or J_e⁻ᵀ.

The determinant factorises:

$$\det J_e = -\frac{r^2}{2b}\,(d + L_a)\, L_1 L_2 \sin\theta_2$$

Two lessons sit in that formula.

- **Why a point ahead of the axle.** The factor (d + L_a) is the distance from the wheel axle to
  the platform point. The axle's midpoint can only move along the heading (lesson 1), so choosing it
  as y would make J_e singular everywhere. A point ahead of the axle can be driven in any direction
  — the platform turns to do it — and tracking it makes the platform carry the arm along.
- **The arm's singularity.** sin θ₂ = 0 when the arm is stretched (θ₂ = 0) or folded (θ₂ = π).
  There the arm cannot move its tip along itself: η̇_r = J_e⁻¹Ẋ_r asks for unbounded joint rates and
  the torques τ = J_eᵀτ_x of the control law (26) follow.

The app's scenario is the controller *without* force compensation (F̂ = 0 in (26)) under a strong
constant push F = [100, 40] N. The force stretches the arm toward θ₂ = 0 (even the paper's
[50, 20] N brings it close, Fig. 3); watch det J_e, |sin θ₂| and the torques.

**Try in the app**
- Watch the chart *Arm: sin θ₂* (det J_e is proportional to it) beside the torques. Note when
  |sin θ₂| gets small and what the arm and the torques do then.
- Switch the controller to `estimated` with the same force: the arm stays bent.
- Lower the force to the paper's [50, 20] N with no compensation: how close to θ₂ = 0 does it get?

**Questions**
1. Compute det J_e for the paper's q(0) (θ₂ = −π/4) from the formula and compare with the
   `det_J_e` column of *Download CSV* (Run tab) at t = 0.
2. Why does the platform's position not appear in det J_e, and why does φ not either?
3. The arm is singular at θ₂ = 0 and at θ₂ = π. Which one can an outward push cause, and which an
   inward one?
"""

CLAIM = (
    "det J_e / sin θ₂ equals −(r²/2b)(d + L_a)L₁L₂ all along a run; without force compensation a "
    "[100, 40] N push stretches the arm to |sin θ₂| < 0.05, where the torques spike more than "
    "ten-fold over those of the compensated run."
)

SCENARIO = Scenario(controller="none", trajectory="paper", force="constant", force_x=100.0, force_y=40.0, duration=25.0)


def det_constant() -> float:
    """−(r²/2b)(d + L_a)L₁L₂ from the URDF's geometry (Table 1)."""
    g = load_robot().geometry
    return -(g.r**2 / (2 * g.b)) * (g.d + g.L_a) * g.L_1 * g.L_2


def peak_torque(rec: Recording, after: float = 3.0) -> float:
    """max |τ| over the four motors after the initial transient [N m]."""
    t = rec.column("t")
    tau = rec.columns("tau_r", "tau_l", "tau_1", "tau_2")
    return float(np.abs(tau[t > after]).max())


def check() -> Verdict:
    """The det J_e identity on a compensated run; the stretched arm on the uncompensated one."""
    compensated = run(SCENARIO, controller="estimated")
    stretched = run(SCENARIO)
    c = det_constant()
    ratio = compensated.column("det_J_e") / np.sin(compensated.column("theta_2"))
    sin_min = float(np.abs(np.sin(stretched.column("theta_2"))).min())
    tau_ok, tau_bad = peak_torque(compensated), peak_torque(stretched)
    measured = {
        "−(r²/2b)(d+L_a)L₁L₂": c,
        "max |det J_e/sin θ₂ − it| / |it|": float(np.abs(ratio / c - 1).max()),
        "compensated: min |sin θ₂|": float(np.abs(np.sin(compensated.column("theta_2"))).min()),
        "compensated: peak |τ| after 3 s [N m]": tau_ok,
        "uncompensated: min |sin θ₂|": sin_min,
        "uncompensated: peak |τ| after 3 s [N m]": tau_bad,
        "uncompensated: stopped at t [s]": float(stretched.column("t")[-1]),
    }
    conditions = {
        "det J_e / sin θ₂ matches the closed form to 1e-9": measured["max |det J_e/sin θ₂ − it| / |it|"] < 1e-9,
        "the compensated arm stays bent (|sin θ₂| > 0.5)": measured["compensated: min |sin θ₂|"] > 0.5,
        "the uncompensated arm is stretched (|sin θ₂| < 0.05)": sin_min < 0.05,
        "its torques spike > 10× the compensated peak": tau_bad > 10 * tau_ok,
    }
    return verdict(
        measured,
        conditions,
        f"det J_e follows the closed form; pushed without compensation the arm reaches |sin θ₂| = "
        f"{sin_min:.3f} and the torques reach {tau_bad:.0f} N m ({tau_bad / tau_ok:.0f}× the compensated "
        f"peak); the run ended '{stretched.status}' at t = {stretched.column('t')[-1]:.2f} s.",
    )


LESSON = Lesson(2, "extended_task", TITLE, TEXT, SCENARIO, CLAIM, check)

if __name__ == "__main__":
    raise SystemExit(lesson_main(LESSON))
