"""Tracking without force compensation: the steady offset e = −F/(ΛK)

The controller of Eq. (26) with F̂ = 0 under a constant push, for three pairs of gains.
Run `python lessons/03_no_compensation.py --headless` to check the claim, or without `--headless`
to open the app on this lesson.
"""

from __future__ import annotations

import numpy as np

from app.cli import lesson_main
from app.lesson import Lesson, Verdict
from app.sim.scenario import Scenario
from lessons._common import run, verdict

TITLE = "Tracking without force compensation: the steady offset e = −F/(ΛK)"

TEXT = r"""
The tracking errors of **Eq. (23)** are e = X_d − X and ė = Ẋ_d − Ẋ; **Eq. (24)** builds the
reference velocity $\dot X_r = \dot X_d + \Lambda e$ and **Eq. (25)** the filtered error
$s = \dot X_r - \dot X = \dot e + \Lambda e$. The control law **Eq. (26)** is

$$\tau_x = M_x \ddot X_r + C_x \dot X_r + G_x + K s - E_x \hat F.$$

Here F̂ = 0: the controller knows the robot but ignores the push. Put the law into the task-space
dynamics (22) and the closed loop is

$$M_x \dot s + (C_x + K)\, s = -E_x F,$$

the paper's (27) with a right-hand side. $E_x = J_e^{-T} J^T = [I_2;\ 0]$: the force enters the
end-effector rows only. Holding still (the `hold` trajectory: X_d constant), the robot comes to
rest with ṡ = 0 and Ẋ = 0, so s = Λe and

$$e_{ee} = -F/(\Lambda K), \qquad e_p = 0.$$

The end-effector gives way along the force by |F|/(ΛK), like a spring of stiffness ΛK; the
platform point does not move at all. Only the product ΛK matters at rest — the same product
that weighs e in the Lyapunov function (28). On the moving paper trajectory (the app's scenario,
the paper's Fig. 3 a1–c1) the terms M_x ṡ and C_x s add to K s, so the offset is only close to
this value and it wobbles.

**Try in the app**
- Run the paper's scenario: the end-effector trails its path by a fixed-looking offset. Compare it
  with F/(ΛK) = [50, 20]/200 m.
- Switch the trajectory to `hold`, then double K; then halve Λ as well.
- Set Λ = 4, K = 50: same product as the paper's gains. Same offset? Same transient?
- Controller tab, *compare with* `estimated`: a translucent orange twin runs Theorem 2 under the
  same force, and a chart above the others plots both end-effector errors.

**Questions**
1. Why does the platform point stay on target although the robot is pushed?
2. Which would you raise to stiffen the end-effector, Λ or K, if you also care about how fast it
   settles and how hard the motors work?
3. In which direction is the end-effector displaced, and why does e = X_d − X carry a minus sign?

**Exercise** (in a terminal): write Eq. (26) with F̂ = 0 yourself. `mm-lab exercise 3 --init my_eq26.py`
writes a template with your part marked; `mm-lab run --controller my_eq26.py` runs it and
`mm-lab grade my_eq26.py --lesson 3` grades it (README: *Write your own controller*).
"""

CLAIM = (
    "Holding still under F = [50, 20] N without F̂, the end-effector settles at e = −F/(ΛK) (to 0.1 %), "
    "so Λ = 2, K = 100 and Λ = 4, K = 50 give the same offset and Λ = 1, K = 400 half of it; the "
    "platform point is not displaced."
)

SCENARIO = Scenario(controller="none", trajectory="paper", force="constant")

#: (Λ, K) pairs; the first two have the same product ΛK.
GAINS: tuple[tuple[float, float], ...] = ((2.0, 100.0), (4.0, 50.0), (1.0, 400.0))


def check() -> Verdict:
    """Hold still under the paper's force with three (Λ, K) pairs; compare e with −F/(ΛK)."""
    F = np.array([SCENARIO.force_x, SCENARIO.force_y])
    measured: dict[str, float] = {}
    rel_errors, platform = [], []
    for lam, K in GAINS:
        rec = run(SCENARIO, trajectory="hold", lam=(lam,), K=(K,), duration=12.0)
        e = rec.columns("e_x_ee", "e_y_ee", "e_x_p", "e_y_p")[-1]
        predicted = -F / (lam * K)
        rel = float(np.linalg.norm(e[:2] - predicted) / np.linalg.norm(predicted))
        measured[f"Λ={lam:g}, K={K:g}: e_x_ee [m]"] = float(e[0])
        measured[f"Λ={lam:g}, K={K:g}: e_y_ee [m]"] = float(e[1])
        measured[f"Λ={lam:g}, K={K:g}: |e − (−F/ΛK)| / |F/ΛK|"] = rel
        measured[f"Λ={lam:g}, K={K:g}: |e_p| [m]"] = float(np.linalg.norm(e[2:]))
        rel_errors.append(rel)
        platform.append(float(np.linalg.norm(e[2:])))
    conditions = {
        "e_ee = −F/(ΛK) within 0.1 % for every (Λ, K)": max(rel_errors) < 1e-3,
        "the platform point stays put (|e_p| < 1e-5 m)": max(platform) < 1e-5,
    }
    return verdict(
        measured,
        conditions,
        f"the offset matches −F/(ΛK) to {max(rel_errors):.1e} (relative) for all three gain pairs, "
        f"and the platform point is off by at most {max(platform):.1e} m.",
    )


LESSON = Lesson(3, "no_compensation", TITLE, TEXT, SCENARIO, CLAIM, check)

if __name__ == "__main__":
    raise SystemExit(lesson_main(LESSON))
