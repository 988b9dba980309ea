"""Your turn: hold the end-effector still while someone pushes it

A challenge with a score (app/sim/challenge.py): the percentage of the pushed time the
end-effector stays within 2 cm of its target. Run `python lessons/09_your_turn.py --headless` to
play a scripted push, or without `--headless` to open the app and push it yourself.
"""

from __future__ import annotations

import numpy as np

from app.cli import lesson_main
from app.lesson import Lesson, Verdict
from app.sim.challenge import DEFAULT_BOUND, ChallengeScore, challenge_score
from app.sim.forces import CallableForce
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from lessons._common import q0_on_reference, verdict

TITLE = "Your turn: hold the end-effector still while someone pushes it"

TEXT = f"""
Everything so far, in your hands. The robot holds its end-effector at X_d(0) (the `hold`
trajectory) and a person — you, with the drag handle — pushes it. Your job, as the control
designer: keep |e_ee| = |r_d − r| of **Eq. (23)** within **{100 * DEFAULT_BOUND:.0f} cm** for as much of the
pushed time as you can.

**The score** is the percentage of the time the end-effector is pushed (|F| ≥ 5 N) during which
|e_ee| ≤ {100 * DEFAULT_BOUND:.0f} cm. The app shows it live; the same function scores the headless run.

What you know by now:

- without compensation (F̂ = 0 in **Eq. (26)**) the end-effector gives way by |F|/(ΛK) — a 36 N push
  moves it 18 cm with the paper's gains (lesson 3);
- the estimator **Eq. (34)** cancels a push after a lag of about K·K_f (lessons 5 and 6) — a person's
  push ramps up and down, so Assumption 3 never quite holds;
- a faster estimator overshoots, and too stiff a gain makes the simulation diverge (lesson 8);
- the arm must not be stretched toward θ₂ = 0 (lesson 2).

The scenario starts with Theorem 2's controller and the paper's gains, at rest on target.

**Try in the app: play**
1. Press Reset, then drag the end-effector: push, hold a few seconds, let go, push elsewhere. Read
   the score.
2. Change one thing at a time — controller, K_f, K, Λ — reset and play the same push again.
3. Invite someone else to push while you tune. Who wins?

**Questions**
1. Which single change raised your score most, and which lesson explains why?
2. Why does the score fall mostly while the push ramps up or down, rather than while it is held?
3. Could the `measured` controller (an ideal sensor) score 100? What would a noisy sensor do?
"""

CLAIM = (
    "Against the same scripted push, the estimated controller (Theorem 2, the paper's gains) keeps "
    "the end-effector within 2 cm for a much larger share of the pushed time than the controller "
    "without compensation, and a faster estimator (K_f = 10⁻³) scores higher still."
)

Q0 = q0_on_reference("hold")
SCENARIO = Scenario(controller="estimated", trajectory="hold", force="drag", q0=Q0, duration=120.0)

#: The scripted person: (start [s], ramp [s], hold [s], force [N]) of each push.
PUSHES: tuple[tuple[float, float, float, tuple[float, float]], ...] = (
    (1.0, 1.0, 3.0, (30.0, -20.0)),
    (6.0, 1.0, 3.0, (-25.0, 35.0)),
)


def _smoothstep(t: float, t0: float, t1: float) -> float:
    x = min(max((t - t0) / (t1 - t0), 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


def scripted_push(t: float) -> np.ndarray:
    """The force [N] a person applies at time t: smooth ramps up, holds, smooth ramps down."""
    F = np.zeros(2)
    for start, ramp, hold, F0 in PUSHES:
        up = _smoothstep(t, start, start + ramp)
        down = _smoothstep(t, start + ramp + hold, start + 2 * ramp + hold)
        F += np.asarray(F0) * (up - down)
    return F


def play(**changes: object) -> ChallengeScore:
    """Score one controller setting against the scripted push (12 s)."""
    scenario = SCENARIO.replace(duration=12.0, **changes)
    rec = Simulation(scenario, force=CallableForce(scripted_push)).run()
    if rec.status != "ok":
        raise RuntimeError(f"the challenge run stopped: {rec.message}")
    return challenge_score(rec)


def check() -> Verdict:
    """The scripted push against no compensation, the estimator, and a faster estimator."""
    scores = {
        "none": play(controller="none"),
        "estimated": play(),
        "estimated, K_f = 1e-3": play(Kf=(1e-3,)),
    }
    measured: dict[str, float] = {}
    for name, s in scores.items():
        measured[f"{name}: score"] = s.score
        measured[f"{name}: max |e_ee| while pushed [m]"] = s.max_error
    measured["pushed time [s]"] = scores["none"].pushed_time
    none, est, fast = (s.score for s in scores.values())
    conditions = {
        "the push lasts > 5 s": scores["none"].pushed_time > 5.0,
        "estimated beats none by > 30 points": est > none + 30,
        "K_f = 1e-3 beats the paper's K_f": fast > est,
    }
    return verdict(
        measured,
        conditions,
        f"scores: none {none:.0f}, estimated {est:.0f}, estimated with K_f = 1e-3 {fast:.0f} (out of 100).",
    )


LESSON = Lesson(9, "your_turn", TITLE, TEXT, SCENARIO, CLAIM, check, challenge_bound=DEFAULT_BOUND)

if __name__ == "__main__":
    raise SystemExit(lesson_main(LESSON))
