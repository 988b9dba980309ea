"""The nonholonomic platform: the wheels forbid sideways motion

The residual of A(q)q̇ = 0, Eq. (2), measured from a recorded run by finite differences.
Run `python lessons/01_nonholonomic_platform.py --headless` to check the claim, or without
`--headless` to open the app on this lesson.
"""

from __future__ import annotations

import numpy as np

from app.cli import lesson_main
from app.lesson import Lesson, Verdict
from app.model.robot import load_robot
from app.sim.forces import CallableForce
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from lessons._common import verdict

TITLE = "The nonholonomic platform: the wheels forbid sideways motion"

TEXT = r"""
The platform rolls on two driven wheels. A wheel can roll and the platform can turn, but no wheel
can slide along its axle. With q = [x_c, y_c, φ, θ_r, θ_l, θ₁, θ₂] these are m = 3 velocity
constraints, **Eq. (2)**: $A(q)\,\dot q = 0$, whose rows (Appendix) say

- no side slip: $-\sin\phi\, \dot x_c + \cos\phi\, \dot y_c - d\, \dot\phi = 0$
- the right wheel rolls: $-\cos\phi\, \dot x_c - \sin\phi\, \dot y_c - b\, \dot\phi + r\, \dot\theta_r = 0$
- the left wheel rolls: $-\cos\phi\, \dot x_c - \sin\phi\, \dot y_c + b\, \dot\phi + r\, \dot\theta_l = 0$

They restrict velocities, not positions: the platform can still reach every (x, y, φ) by
manoeuvring, so they cannot be integrated into constraints on q — they are *nonholonomic*. Every
allowed velocity is $\dot q = S(q)\,\dot\eta$, **Eq. (7)**, with the four free rates
$\dot\eta = [\dot\theta_r, \dot\theta_l, \dot\theta_1, \dot\theta_2]$ of **Eq. (8)**, and $S^T(q)A^T(q) = 0$,
**Eq. (9)**. Multiplying the Lagrange equations (13) by Sᵀ removes
the constraint forces Aᵀλ and leaves the reduced model (14) that every controller here uses.

Read the first row again: the point that cannot move sideways is the **midpoint of the wheel
axle**. The centre of mass (x_c, y_c) sits d = 0.116 m ahead of it and *does* move sideways, at
d φ̇, whenever the platform turns.

The run: Theorem 2's controller tracks the paper's trajectory (section 5). The platform starts
facing y (φ = π/2) and has to turn onto the x axis; the headless check also pushes the
end-effector sideways for a few seconds. The claim is measured from the recording alone: q̇ by
central differences of x_c, y_c, φ, θ_r, θ_l, then A(q) q̇.

**Try in the app**
- Drag the end-effector sideways to the platform's heading. The platform cannot slide: it turns
  and rolls, and the arm takes up the rest.
- Watch the stripes on the wheels while the platform turns: turning needs θ̇_r ≠ θ̇_l, since
  $\dot\phi = r(\dot\theta_r - \dot\theta_l)/(2b)$. *Download CSV* (Run tab) has `phi` and the wheel
  rates `theta_r_dot`, `theta_l_dot` to check it.

**Questions**
1. Why does the centre of mass move sideways when the platform turns, although no wheel slides?
   How fast does it move for the φ̇ you see?
2. Seven coordinates, three constraints: how many independent velocities are left, and which
   are they?
3. The constraints are on velocities only. How would you park the platform 0.5 m to its left?
"""

CLAIM = (
    "The wheel axle never moves sideways: the residual of A(q)q̇ = 0 computed from the recorded "
    "motion stays below 10⁻³ of the forward speed, while the centre of mass does move sideways "
    "(at d φ̇) when the platform turns."
)

SCENARIO = Scenario(controller="estimated", trajectory="paper", force="drag", duration=20.0)


def sideways_push(t: float) -> tuple[float, float]:
    """A hand pushing the end-effector along −y (sideways once the platform runs along x), 8-12 s."""
    ramp = float(np.clip(t - 8.0, 0.0, 1.0) - np.clip(t - 11.0, 0.0, 1.0))
    return 0.0, -40.0 * ramp


def constraint_residual(rec: Recording) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A(q) q̇ (n, 3) with q̇ from central differences, forward speed and COM lateral speed [m/s]."""
    g = load_robot().geometry
    t = rec.column("t")
    x, y, phi, th_r, th_l = (rec.column(n) for n in ("x_c", "y_c", "phi", "theta_r", "theta_l"))
    dx, dy, dphi, dr, dl = (np.gradient(v, t, edge_order=2) for v in (x, y, phi, th_r, th_l))
    s, c = np.sin(phi), np.cos(phi)
    residual = np.stack(
        [
            -s * dx + c * dy - g.d * dphi,
            -c * dx - s * dy - g.b * dphi + g.r * dr,
            -c * dx - s * dy + g.b * dphi + g.r * dl,
        ],
        axis=1,
    )
    forward = c * dx + s * dy
    com_lateral = -s * dx + c * dy
    return residual, forward, com_lateral


def check() -> Verdict:
    """Run the scenario with a sideways push and measure the constraint residual."""
    rec = Simulation(SCENARIO, force=CallableForce(sideways_push)).run()
    residual, forward, com_lateral = constraint_residual(rec)
    v_max = float(np.abs(forward).max())
    measured = {
        "max |no-side-slip residual| [m/s]": float(np.abs(residual[:, 0]).max()),
        "max |rolling residuals| [m/s]": float(np.abs(residual[:, 1:]).max()),
        "max forward speed [m/s]": v_max,
        "max |COM lateral speed| = max |d φ̇| [m/s]": float(np.abs(com_lateral).max()),
        "max |F| of the push [N]": float(np.hypot(rec.column("f_x"), rec.column("f_y")).max()),
    }
    ratio = float(np.abs(residual).max()) / v_max
    measured["max |A(q)q̇| / max forward speed"] = ratio
    conditions = {
        "run completed": rec.status == "ok",
        "max |A(q)q̇| < 1e-3 × max forward speed": ratio < 1e-3,
        "the COM moves sideways (> 0.1 × forward speed)": measured["max |COM lateral speed| = max |d φ̇| [m/s]"]
        > 0.1 * v_max,
    }
    return verdict(
        measured,
        conditions,
        f"|A(q)q̇| stays at {ratio:.1e} of the forward speed (finite-difference error), even while "
        "pushed sideways; the centre of mass moves sideways at d φ̇: only the axle is constrained.",
    )


LESSON = Lesson(1, "nonholonomic_platform", TITLE, TEXT, SCENARIO, CLAIM, check)

if __name__ == "__main__":
    raise SystemExit(lesson_main(LESSON))
