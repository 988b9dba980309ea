"""Unknown parameters (Theorem 3): tracking recovers, Ψ̂ does not reach Ψ

Identifiability of Ψ from the regressor Y of Property 6, and persistent excitation: the paper's
trajectory against the exciting one. Run `python lessons/07_parameter_estimation.py --headless`
to check the claim, or without `--headless` to open the app on this lesson.
"""

from __future__ import annotations

import numpy as np

from app.cli import lesson_main
from app.control.references import make_reference
from app.lesson import Lesson, Verdict
from app.model.dynamics import plant_model
from app.model.parameters import PSI_NAMES, psi_from_model
from app.model.robot import load_robot
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from lessons._common import ee_error, q0_on_reference, run, verdict

TITLE = "Unknown parameters (Theorem 3): tracking recovers, Ψ̂ does not reach Ψ"

TEXT = r"""
Theorem 3 drops the model too. By Property 6 the dynamics are linear in
$\Psi = [m_c, m_w, m_1, m_2, I_c, I_w, I_1, I_2]$:

$$M_x \ddot X_r + C_x \dot X_r + G_x = Y(q, \dot q, \dot X_r, \ddot X_r)\, \Psi.$$

The law is **Eq. (43)**, $\tau_x = Y \hat\Psi + K s - E_x \hat F$, with F̂ adapted by **Eq. (44)** and Ψ̂ by
**Eq. (45)**, $\dot{\hat\Psi} = K_u^{-T} Y^T s$, from Ψ̂(0) = 0. The closed loop is **Eq. (46)** and the Lyapunov
function **Eq. (47)** gives e, ė → 0 — tracking recovers. Part (3) adds: *if the columns of
$Z = [-E_x,\ Y]$ are independent*, F̂ → F and Ψ̂ → Ψ. They never are:

- **m_w and I_w only appear as I_w + r² m_w.** A rolling wheel's centre moves at r θ̇, so its kinetic
  energy is $½\,(I_w + r^2 m_w)\, \dot\theta^2$. At every instant the column of m_w in Y is r² times the column of
  I_w, and Y (8 columns) has rank ≤ 7 over *any* motion. Only 7 combinations are identifiable:
  m_c, I_w + r²m_w, m_1, m_2, I_c, I_1, I_2.
- **Even those need persistent excitation.** After its start the paper's platform runs straight at
  constant speed, so little in Y involves the platform's mass and inertia; the arm only sways at
  0.1 Hz. The `exciting` trajectory weaves the platform and moves the end-effector on several
  faster frequencies.
- **And a fast enough adaptation.** From (46), $s \approx K^{-1} Y \tilde\Psi$ when the robot tracks well, so (45) makes
  $\dot{\tilde\Psi} \approx -K_u^{-1} Y^T K^{-1} Y \tilde\Psi$: a direction v of Ψ̃ is learned once
  $\int v^T Y^T Y v\, dt / (K K_u)$ exceeds a few.
  The paper's K_u = 2 for every parameter is far too slow for inertias of 10⁻⁴ kg m². The check
  scales K_u per parameter, $K_{u,i} = \kappa/\psi_i^2$ with κ = 0.005 and ψ_i Table 2's orders of magnitude
  (Remark 5: the parameters lie in a known range), and counts the directions with
  $\sigma_i^2\, (T - 5\,\mathrm{s})/(K \kappa) > 3$, σ_i being the singular values of Y·diag(Ψ)
  (RMS, after 5 s): newtons per 100 % error along each direction.

Tracking recovers whatever Ψ̂ does because the loop only needs $Y\tilde\Psi - E_x \tilde F \to 0$ *along the motion
actually flown* — not Ψ̃ → 0. Nothing in (45) keeps Ψ̂ physical either: on the paper's run some
estimates settle below zero (a negative link inertia, for instance). The paper's law has no
projection onto the known parameter set of Assumption 2; adding one is a classic extension.

**Try in the app**
- The scenario is the paper's (Fig. 7): watch the end-effector error go to zero while the Ψ̂ plots
  settle at values that are not Table 2's.
- Switch to the `exciting` trajectory. Lower K_u and compare how far each Ψ̂ gets.
- Add a payload: the adaptive controller absorbs it into Ψ̂ (which Ψ cannot even describe exactly).

**Questions**
1. Show from the wheel's kinetic energy that only I_w + r²m_w can be estimated. What is its true
   value, and how big is the torque it explains for a wheel acceleration of 2 rad/s²?
2. Why does the force estimate F̂ converge on the paper's run while Ψ̂ does not?
3. Which parameters does the paper's straight platform line leave unexcited? Which does the arm's
   sway excite?
4. Why is the wheel combination I_w + r²m_w still not learned on the exciting trajectory?

**Exercise** (in a terminal): write Theorem 3, Eqs. (43)–(45) yourself. `mm-lab exercise 7 --init my_theorem3.py`
writes a template with your part marked; `mm-lab run --controller my_theorem3.py` runs it and
`mm-lab grade my_theorem3.py --lesson 7` grades it (README: *Write your own controller*).
"""

CLAIM = (
    "Tracking recovers while Ψ̂ settles far from Ψ; m_w's column of Y is r² times I_w's, so Y has "
    "rank 7 over a whole run; with K_u scaled per parameter, the exciting trajectory lets Eq. (45) "
    "learn at least 5 of the 7 identifiable combinations to within 10 % in 60 s, the paper's at most 1."
)

SCENARIO = Scenario(controller="adaptive", trajectory="paper", force="constant")

#: Orders of magnitude of Table 2 (Psi order) that scale K_u,i = KAPPA / PSI_SCALE_i**2.
PSI_SCALE: tuple[float, ...] = (20.0, 0.2, 2.0, 1.0, 0.3, 2e-4, 0.2, 0.02)
KAPPA = 0.005
DURATION = 60.0  #: [s] of the excitation runs
SKIP = 5.0  #: [s] of initial transient left out of the excitation measure
COMBOS = ("m_c", "I_w + r²m_w", "m_1", "m_2", "I_c", "I_1", "I_2")
_COLS = [PSI_NAMES.index(n) for n in ("m_c", "I_w", "m_1", "m_2", "I_c", "I_1", "I_2")]


def combos(psi: np.ndarray, r: float) -> np.ndarray:
    """The 7 identifiable combinations of Ψ (COMBOS order)."""
    psi = np.asarray(psi, dtype=float)
    out = psi[_COLS].copy()
    out[1] = psi[PSI_NAMES.index("I_w")] + r**2 * psi[PSI_NAMES.index("m_w")]
    return out


def regressors(rec: Recording, after: float = 0.0, every: int = 5) -> np.ndarray:
    """Y (n, 4, 8) of Property 6 at the recorded states, with X_dot_r, X_ddot_r from Eq. (24)."""
    model = plant_model(load_robot())
    lam = np.broadcast_to(np.asarray(rec.scenario["lam"], dtype=float), (4,))
    rows = rec.data[::every]
    rows = rows[rows[:, 0] >= after]
    sub = Recording(rows, rec.scenario, rec.status, rec.message)
    _, dX_d, ddX_d = make_reference(rec.scenario["trajectory"]).sample(sub.column("t"))
    q = sub.columns("x_c", "y_c", "phi", "theta_r", "theta_l", "theta_1", "theta_2")
    eta_dot = sub.columns("theta_r_dot", "theta_l_dot", "theta_1_dot", "theta_2_dot")
    e = sub.columns("e_x_ee", "e_y_ee", "e_x_p", "e_y_p")
    e_dot = sub.columns("edot_x_ee", "edot_y_ee", "edot_x_p", "edot_y_p")
    X_dot_r, X_ddot_r = dX_d + lam * e, ddX_d + lam * e_dot
    return np.array([model.regressor(q[i], eta_dot[i], X_dot_r[i], X_ddot_r[i]) for i in range(len(q))])


def excitation(rec: Recording, psi: np.ndarray, r: float) -> np.ndarray:
    """Singular values of Y₇·diag(Ψ₇) / √n after SKIP: RMS newtons per 100 % error per direction."""
    Y = regressors(rec, after=SKIP)
    Y7 = Y.reshape(-1, 8)[:, _COLS] * combos(psi, r)
    return np.linalg.svd(Y7 / np.sqrt(len(Y)), compute_uv=False)


def psi_hat(rec: Recording) -> np.ndarray:
    """Ψ̂ at the end of a run."""
    return rec.columns(*(f"{n}_hat" for n in PSI_NAMES))[-1]


def check() -> Verdict:
    """The paper's run (Fig. 7) and two excitation runs with K_u scaled per parameter."""
    robot = load_robot()
    r = robot.geometry.r
    psi = psi_from_model(robot.model)
    truth = combos(psi, r)
    measured: dict[str, float] = {}

    paper = run(SCENARIO)
    Y = regressors(paper).reshape(-1, 8)
    i_mw, i_Iw = PSI_NAMES.index("m_w"), PSI_NAMES.index("I_w")
    identity = float(np.abs(Y[:, i_mw] - r**2 * Y[:, i_Iw]).max() / np.abs(Y).max())
    sv = np.linalg.svd(Y / np.linalg.norm(Y, axis=0), compute_uv=False)  # columns scaled to unit norm
    F_err = float(np.linalg.norm(paper.columns("f_x_hat", "f_y_hat")[-1] - [SCENARIO.force_x, SCENARIO.force_y]))
    rel_paper = (combos(psi_hat(paper), r) - truth) / truth
    measured["max |Y_m_w − r² Y_I_w| / max |Y|"] = identity
    measured["σ₈/σ₁ of Y stacked over the run (unit columns)"] = float(sv[7] / sv[0])
    measured["σ₇/σ₁ of Y stacked over the run (unit columns)"] = float(sv[6] / sv[0])
    e_final = float(ee_error(paper)[-1])
    measured["paper gains: final |e_ee| [m]"] = e_final
    measured["paper gains: final |F − F̂| [N]"] = F_err
    for name, value in zip(COMBOS, rel_paper, strict=True):
        measured[f"paper gains: relative error of {name}"] = float(value)

    Ku = tuple(KAPPA / s**2 for s in PSI_SCALE)
    learned: dict[str, int] = {}
    within: dict[str, int] = {}
    wheel: dict[str, float] = {}
    for trajectory in ("paper", "exciting"):
        rec = run(SCENARIO, trajectory=trajectory, Ku=Ku, duration=DURATION, q0=q0_on_reference(trajectory))
        sigma = excitation(rec, psi, r)
        depth = sigma**2 * (DURATION - SKIP) / (SCENARIO.K[0] * KAPPA)
        rel = (combos(psi_hat(rec), r) - truth) / truth
        learned[trajectory] = int(np.sum(depth > 3))
        within[trajectory] = int(np.sum(np.abs(rel) < 0.10))
        wheel[trajectory] = float(abs(rel[1]))
        for k, s in enumerate(sigma, start=1):
            measured[f"{trajectory}: σ_{k} of Y·diag(Ψ) [N RMS]"] = float(s)
        measured[f"{trajectory}: directions learned (σ²(T−5)/(Kκ) > 3)"] = float(learned[trajectory])
        for name, value in zip(COMBOS, rel, strict=True):
            measured[f"{trajectory}: relative error of {name}"] = float(value)
        measured[f"{trajectory}: combinations within 10 %"] = float(within[trajectory])
        measured[f"{trajectory}: final |e_ee| [m]"] = float(ee_error(rec)[-1])

    conditions = {
        "m_w's column = r² × I_w's (to 1e-12)": identity < 1e-12,
        "Y has rank 7: σ₈/σ₁ < 1e-12 and σ₇/σ₁ > 1e-3": sv[7] / sv[0] < 1e-12 and sv[6] / sv[0] > 1e-3,
        "paper gains: tracking recovers (|e_ee| < 5 mm, |F − F̂| < 1 N)": e_final < 5e-3 and F_err < 1.0,
        "paper gains: Ψ̂ far from Ψ (m_c off by > 50 %)": abs(rel_paper[0]) > 0.5,
        "exciting: ≥ 5 directions learned, paper: ≤ 1": learned["exciting"] >= 5 and learned["paper"] <= 1,
        "exciting: ≥ 5 combinations within 10 %, paper: ≤ 1": within["exciting"] >= 5 and within["paper"] <= 1,
        "I_w + r²m_w is not learned on either (> 50 % off)": min(wheel.values()) > 0.5,
    }
    return verdict(
        measured,
        conditions,
        f"with the paper's gains e → 0 and F̂ → F but the m_c estimate is {100 * rel_paper[0]:+.0f} % off; Y has rank 7 "
        f"(σ₈/σ₁ = {sv[7] / sv[0]:.0e}); with K_u scaled, {within['exciting']} of 7 combinations come within "
        f"10 % on the exciting trajectory ({learned['exciting']} directions excited enough), "
        f"{within['paper']} on the paper's ({learned['paper']}); the wheel combination is learned on neither.",
    )


LESSON = Lesson(7, "parameter_estimation", TITLE, TEXT, SCENARIO, CLAIM, check)

if __name__ == "__main__":
    raise SystemExit(lesson_main(LESSON))
