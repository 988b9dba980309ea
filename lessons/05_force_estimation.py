"""Sensorless force estimation (Theorem 2): F̂ → F and the K_f trade-off

The adaptation law of Eq. (34) for three values of K_f, the robot held still under a step force.
Run `python lessons/05_force_estimation.py --headless` to check the claim, or without
`--headless` to open the app on this lesson.
"""

from __future__ import annotations

import math

import numpy as np

from app.cli import lesson_main
from app.lesson import Lesson, Verdict
from app.model.dynamics import plant_model
from app.model.robot import load_robot
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from lessons._common import ee_error, q0_on_reference, run, verdict

TITLE = "Sensorless force estimation (Theorem 2): F̂ → F and the K_f trade-off"

TEXT = r"""
Theorem 2 replaces the sensor by an estimate. The law is **Eq. (33)** (the same as (26)) and F̂
adapts by **Eq. (34)**:

$$\dot{\hat F} = -K_f^{-T} E_x^T s,$$

using only positions and velocities (encoders). The closed loop is **Eq. (35)**,

$$M_x \dot s + (C_x + K)\, s + E_x \tilde F = 0, \qquad \tilde F = F - \hat F,$$

and the Lyapunov function **Eq. (36)** adds $\frac{1}{2}\tilde F^T K_f \tilde F$ to (28). Its derivative
(41) is $-e^T \Lambda K \Lambda e - \dot e^T K \dot e$, so e, ė → 0, and then (35) gives $E_x \tilde F = 0$: since
$E_x = [I_2;\ 0]$ has independent columns, **F̂ → F**.

How fast? On the end-effector rows, with m the effective mass there (from M_x), (35) and (34) give

$$m \ddot s + K \dot s + s / K_f = 0,$$

a second-order loop with natural frequency $\omega = 1/\sqrt{m K_f}$ and damping
$\zeta = \frac{K}{2}\sqrt{K_f/m}$:

- **large K_f** (ζ > 1): F̂ creeps up like a first-order lag of time constant $K K_f$ — the 2 % settling
  time is about $\ln 50 \cdot K K_f \approx 3.9\, K K_f$ — and while it creeps, the uncompensated part of F pushes
  the end-effector off (lesson 3);
- **small K_f** (ζ < 1, below the critical $K_f = 4m/K^2$): F̂ is fast but overshoots F and rings.

A real estimator has one more cost: s comes from differentiated encoder signals, and a small K_f
passes their noise into F̂ (this simulator's encoders are ideal, so it is not shown here).

The scenario holds the robot still at X_d(0) and starts it at rest on target, so the only thing
that happens is the estimator meeting the paper's F = [50, 20] N at t = 0.

**Try in the app**
- Watch F̂ against F with K_f = 5·10⁻³ (the paper's), then 10⁻³, then 10⁻⁴, pressing Reset after
  each change (once F̂ has converged, a new K_f has nothing left to show).
- Watch the end-effector error at the same time: which K_f disturbs the tracking least?
- Try K_f = 10⁻⁷. What happens, and why? (Lesson 8.)
- *Compare with* `none` (Controller tab): the orange twin has no F̂ and gives way by F/(ΛK).

**Questions**
1. From $m \ddot s + K \dot s + s/K_f = 0$, derive the critical K_f. Which m applies in x and which in y, and
   why are they different for this pose?
2. Why does the settling time grow in proportion to K_f, but not below the critical value?
3. The paper's Fig. 4 shows F̂ converging "within a small transient phase". Which K_f would you
   choose for a real robot, and what would you want to know first?

**Exercise** (in a terminal): write Theorem 2, Eqs. (33)–(34) yourself. `mm-lab exercise 5 --init my_theorem2.py`
writes a template with your part marked; `mm-lab run --controller my_theorem2.py` runs it and
`mm-lab grade my_theorem2.py --lesson 5` grades it (README: *Write your own controller*).
"""

CLAIM = (
    "F̂ → F for every K_f; above the critical K_f = 4m/K² it rises without overshoot and settles "
    "(within 2 %) in about 3.9·K·K_f, below it it is faster but overshoots F by more than 10 %."
)

Q0 = q0_on_reference("hold")
SCENARIO = Scenario(controller="estimated", trajectory="hold", force="constant", q0=Q0, duration=20.0)

#: K_f values compared: below critical, just above, the paper's.
KF_VALUES: tuple[float, ...] = (1e-4, 1e-3, 5e-3)


def step_response(rec: Recording, F: np.ndarray) -> tuple[float, float]:
    """(2 % settling time [s], overshoot = max over axes of (F̂_i − F_i)/F_i) of F̂'s response."""
    t = rec.column("t")
    F_hat = rec.columns("f_x_hat", "f_y_hat")
    outside = np.nonzero(np.linalg.norm(F_hat - F, axis=1) > 0.02 * np.linalg.norm(F))[0]
    settle = float(t[min(outside[-1] + 1, len(t) - 1)]) if outside.size else 0.0
    return settle, float(np.max((F_hat - F) / F))


def critical_kf() -> tuple[float, float]:
    """4m/K² for the two end-effector effective masses m (eigenvalues of M_x's end-effector block)."""
    M_x = plant_model(load_robot()).task_space_dynamics(np.asarray(Q0), np.zeros(4)).M_x
    m = np.linalg.eigvalsh(M_x[:2, :2] - M_x[:2, 2:] @ np.linalg.solve(M_x[2:, 2:], M_x[2:, :2]))
    K = SCENARIO.K[0]
    return float(4 * m[0] / K**2), float(4 * m[1] / K**2)


def check() -> Verdict:
    """Step responses of F̂ for K_f below and above critical."""
    F = np.array([SCENARIO.force_x, SCENARIO.force_y])
    K = SCENARIO.K[0]
    kf_lo, kf_hi = critical_kf()
    measured: dict[str, float] = {"critical K_f (light axis)": kf_lo, "critical K_f (heavy axis)": kf_hi}
    settle, overshoot, final, peak_e = {}, {}, {}, {}
    for Kf in KF_VALUES:
        rec = run(SCENARIO, Kf=(Kf,), duration=8.0)
        settle[Kf], overshoot[Kf] = step_response(rec, F)
        final[Kf] = float(np.linalg.norm(rec.columns("f_x_hat", "f_y_hat")[-1] - F))
        peak_e[Kf] = float(ee_error(rec).max())
        measured[f"K_f={Kf:g}: 2 % settling time [s]"] = settle[Kf]
        measured[f"K_f={Kf:g}: overshoot of F̂"] = overshoot[Kf]
        measured[f"K_f={Kf:g}: peak |e_ee| [m]"] = peak_e[Kf]
        measured[f"K_f={Kf:g}: final |F − F̂| [N]"] = final[Kf]
    lo, mid, paper = KF_VALUES
    predicted = math.log(50) * K * paper
    measured[f"ln 50 · K · K_f for K_f={paper:g} [s]"] = predicted
    conditions = {
        "F̂ → F (final |F − F̂| < 1e-3 |F|) for every K_f": max(final.values()) < 1e-3 * float(np.linalg.norm(F)),
        f"K_f={lo:g} < critical < K_f={mid:g}": lo < kf_lo and kf_hi < mid,
        f"K_f={lo:g} overshoots by > 10 %": overshoot[lo] > 0.10,
        f"K_f={mid:g} and {paper:g} overshoot by < 1 %": max(overshoot[mid], overshoot[paper]) < 0.01,
        "settling time grows with K_f": settle[lo] < settle[mid] < settle[paper],
        f"K_f={paper:g} settles in ln 50 · K·K_f within 15 %": abs(settle[paper] / predicted - 1) < 0.15,
        "the tracking transient grows with K_f": peak_e[lo] < peak_e[mid] < peak_e[paper],
    }
    return verdict(
        measured,
        conditions,
        f"K_f = {lo:g} settles in {settle[lo]:.2f} s but overshoots by {100 * overshoot[lo]:.0f} %; "
        f"K_f = {paper:g} does not overshoot, settles in {settle[paper]:.2f} s (≈ ln 50·K·K_f = "
        f"{predicted:.2f} s) and lets the end-effector drift {100 * peak_e[paper]:.1f} cm meanwhile.",
    )


LESSON = Lesson(5, "force_estimation", TITLE, TEXT, SCENARIO, CLAIM, check)

if __name__ == "__main__":
    raise SystemExit(lesson_main(LESSON))
