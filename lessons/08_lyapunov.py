"""The Lyapunov function: V(t) decreases, and what breaks it

V of Eq. (36) along runs of Theorem 2's controller: a constant force, gains too stiff for the
fixed-step integrator, and a fast sine force. Run `python lessons/08_lyapunov.py --headless` to
check the claim, or without `--headless` to open the app on this lesson.
"""

from __future__ import annotations

import numpy as np

from app.cli import lesson_main
from app.lesson import Lesson, Verdict
from app.model.parameters import PlantModification
from app.model.robot import load_robot
from app.sim import stiffness
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from app.sim.stiffness import smallest_task_inertia
from lessons._common import run, verdict

TITLE = "The Lyapunov function: V(t) decreases, and what breaks it"

TEXT = r"""
Every theorem of the paper rests on one function. For Theorem 2 it is **Eq. (36)**:

$$V = \frac{1}{2} s^T M_x s + e^T \Lambda K e + \frac{1}{2} \tilde F^T K_f \tilde F,$$

kinetic-like energy of the filtered error, a spring ΛK on the position error, and the force error
weighted by K_f. Along the closed loop (35), using the skew symmetry of Ṁ_x − 2C_x (Property 5)
and the adaptation law (34), its derivative is **Eq. (39)** → **Eq. (41)**:

$$\dot V = -e^T \Lambda K \Lambda e - \dot e^T K \dot e + \dot F^T K_f \tilde F.$$

The last term is the one **Assumption 3** removes (Ḟ = 0 for a constant force). What is left is
never positive, so V never increases: that bounds every signal, and Barbalat's lemma then gives
e, ė → 0. (The app records V using the true M_x and F, which the controller does not know: it is a
diagnostic, not something the robot could compute.)

Three ways to break "V decreases":

- **A fast-changing force.** With Ḟ ≠ 0 the term $\dot F^T K_f \tilde F$ can be positive and V rises. The check
  integrates dV/dt above over the recorded e, ė, F, F̂ and compares it with the recorded V: the rises
  are exactly that term.
- **A gain too stiff for the integrator.** The proof is about the continuous-time system. The
  simulator integrates it with fixed RK4 steps of dt = 1 ms. Near rest (35) reads $M_x \dot s \approx -K s$, whose
  fastest rate is K/m for the lightest effective mass m (the smallest eigenvalue of M_x), and RK4
  is stable on such a decay only while $K\, dt/m < 2.785$. The check computes that limit on K at the
  paper's q(0) and runs 10 % below and 10 % above it: above, V explodes and the run stops as
  'diverged'. The *same* gain with dt = 0.5 ms runs fine — the law was never unstable.
- **A tiny K_f** does the same through the estimator's frequency $1/\sqrt{m K_f}$ (lesson 5).

**Try in the app**
- Watch V with the scenario (constant force): it only goes down. *Download CSV* and plot the `V`
  column on a log scale: what does a straight line tell you?
- Set the force to sine with a 1 s period: V goes up and down.
- Set K = 3000, then K_f = 10⁻⁷. Read the status line. Which dt would rescue each?

**Questions**
1. Show that $-s^T K s + 2 e^T \Lambda K \dot e = -e^T \Lambda K \Lambda e - \dot e^T K \dot e$
   when Λ and K are diagonal (Eq. (31) → (32)).
2. With a sine force V rises and falls but does not grow without bound. What keeps it bounded?
3. Why must a simulator's fixed step be chosen with the gains in mind, and how would you pick dt
   for K = 3000?
"""

CLAIM = (
    "With a constant force V(t) never increases; a 1 s-period sine force makes V rise, by exactly the "
    "term ḞᵀK_fF̃ that Assumption 3 drops; a K above RK4's limit 2.785·m/dt (or K_f = 10⁻⁷) makes the "
    "1 ms integration diverge, while the same K with a 0.5 ms step keeps V decreasing."
)

SCENARIO = Scenario(controller="estimated", trajectory="paper", force="constant")


def rises(V: np.ndarray) -> float:
    """Largest rise of V above its running minimum, max_t [V(t) − min_{τ≤t} V(τ)], relative to V(0)."""
    return float(np.max(V - np.minimum.accumulate(V)) / V[0])


def rk4_gain_limit(scenario: Scenario) -> float:
    """2.785 m/dt: the K at which RK4 stops resolving ṡ = −K M_x⁻¹ s, m = smallest eigenvalue of M_x(q(0))."""
    return stiffness.rk4_gain_limit(
        smallest_task_inertia(load_robot(), PlantModification(), np.asarray(scenario.q0)), scenario.dt
    )


def energy_balance(rec: Recording, after: float = 2.0) -> tuple[float, float, float]:
    """(ΔV recorded, ∫ dV/dt of Eq. (39)-(41) with the Ḟ term, ∫ ḞᵀK_fF̃ alone) over t >= after."""
    sc = rec.scenario
    lam, K, Kf = (np.broadcast_to(np.asarray(sc[k], dtype=float), (n,)) for k, n in (("lam", 4), ("K", 4), ("Kf", 2)))
    t = rec.column("t")
    keep = t >= after
    t = t[keep]
    e = rec.columns("e_x_ee", "e_y_ee", "e_x_p", "e_y_p")[keep]
    e_dot = rec.columns("edot_x_ee", "edot_y_ee", "edot_x_p", "edot_y_p")[keep]
    F = rec.columns("f_x", "f_y")[keep]
    F_tilde = F - rec.columns("f_x_hat", "f_y_hat")[keep]
    F_dot = np.gradient(F, t, axis=0, edge_order=2)
    dissipated = -np.sum(lam * K * lam * e**2 + K * e_dot**2, axis=1)
    injected = np.sum(Kf * F_dot * F_tilde, axis=1)
    V = rec.column("V")[keep]
    return (
        float(V[-1] - V[0]),
        float(np.trapezoid(dissipated + injected, t)),
        float(np.trapezoid(injected, t)),
    )


def check() -> Verdict:
    """Constant force, a fast sine, K on both sides of RK4's limit, the same K at half the step, a tiny K_f."""
    constant = run(SCENARIO, duration=10.0)
    sine = run(SCENARIO, force="sine", force_period=1.0, duration=10.0)
    K_limit = rk4_gain_limit(SCENARIO)
    below = run(SCENARIO, K=(0.9 * K_limit,), duration=3.0)
    stiff = run(SCENARIO, K=(1.1 * K_limit,), duration=3.0)
    stiff_fine = run(SCENARIO, K=(1.1 * K_limit,), duration=3.0, dt=SCENARIO.dt / 2)
    tiny_kf = run(SCENARIO, Kf=(1e-7,), duration=3.0)
    dV, predicted, injected = energy_balance(sine)
    V_const = constant.column("V")
    measured = {
        "constant F: V(0)": float(V_const[0]),
        "constant F: V(end)/V(0)": float(V_const[-1] / V_const[0]),
        "constant F: largest rise of V / V(0)": rises(V_const),
        "sine 1 s: largest rise of V / V(0)": rises(sine.column("V")),
        "sine 1 s: ΔV recorded (t ≥ 2 s)": dV,
        "sine 1 s: ΔV from ∫dV/dt (t ≥ 2 s)": predicted,
        "sine 1 s: ∫ḞᵀK_fF̃ (t ≥ 2 s)": injected,
        "RK4 limit 2.785·m/dt on K at q(0)": K_limit,
        "K=0.9·limit, dt=1 ms: largest rise of V / V(0)": rises(below.column("V")),
        "K=1.1·limit, dt=1 ms: stopped at t [s]": float(stiff.column("t")[-1]),
        "K=1.1·limit, dt=1 ms: V(end)/V(0)": float(stiff.column("V")[-1] / stiff.column("V")[0]),
        "K=1.1·limit, dt=0.5 ms: largest rise of V / V(0)": rises(stiff_fine.column("V")),
        "K_f=1e-7, dt=1 ms: stopped at t [s]": float(tiny_kf.column("t")[-1]),
    }
    conditions = {
        "constant F: V never rises (beyond 1e-9 V(0))": rises(V_const) < 1e-9,
        "constant F: V decays (V(end) < 1e-6 V(0))": measured["constant F: V(end)/V(0)"] < 1e-6,
        "sine: V rises (by > 1 % of V(0))": measured["sine 1 s: largest rise of V / V(0)"] > 0.01,
        "sine: ΔV = ∫(−eᵀΛKΛe − ėᵀKė + ḞᵀK_fF̃) within 1 % of ∫ḞᵀK_fF̃": abs(dV - predicted) < 0.01 * abs(injected),
        "K 10 % below the limit completes, V never rises": below.status == "ok"
        and measured["K=0.9·limit, dt=1 ms: largest rise of V / V(0)"] < 1e-9,
        "K 10 % above the limit diverges at dt = 1 ms, V grows": stiff.status == "diverged"
        and measured["K=1.1·limit, dt=1 ms: V(end)/V(0)"] > 1,
        "the same K at dt = 0.5 ms completes, V never rises": stiff_fine.status == "ok"
        and measured["K=1.1·limit, dt=0.5 ms: largest rise of V / V(0)"] < 1e-9,
        "K_f=1e-7 at dt=1 ms diverges": tiny_kf.status == "diverged",
    }
    return verdict(
        measured,
        conditions,
        f"V only decreases under the constant force; under the 1 s sine the force term injects "
        f"{injected:.1f} J over 8 s and the recorded ΔV matches the integrated Eq. (39) to "
        f"{abs(dV - predicted):.1e}; RK4's limit K < 2.785·m/dt = {K_limit:.0f} holds: 10 % below runs, 10 % above "
        "diverges at 1 ms but not at 0.5 ms; K_f = 1e-7 diverges too.",
    )


LESSON = Lesson(8, "lyapunov", TITLE, TEXT, SCENARIO, CLAIM, check)

if __name__ == "__main__":
    raise SystemExit(lesson_main(LESSON))
