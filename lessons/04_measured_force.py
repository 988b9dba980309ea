"""Measured force (Theorem 1): what a sensor's bias and noise cost

The law of Eq. (26) fed by a force sensor that is clean, biased, or noisy, on the paper's trajectory.
Run `python lessons/04_measured_force.py --headless` to check the claim, or without `--headless`
to open the app on this lesson.
"""

from __future__ import annotations

import numpy as np

from app.cli import lesson_main
from app.lesson import Lesson, Verdict
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from lessons._common import ee_error, platform_error, run, verdict

TITLE = "Measured force (Theorem 1): what a sensor's bias and noise cost"

TEXT = r"""
Theorem 1 assumes a force sensor at the tip: F̂ in the law **Eq. (26)**,
$\tau_x = M_x \ddot X_r + C_x \dot X_r + G_x + K s - E_x \hat F$, is the sensor's reading. If the reading were exact
(F̂ = F) the closed loop would be **Eq. (27)**, $M_x \dot s + (C_x + K)\, s = 0$, the Lyapunov function
$V = ½\, s^T M_x s + e^T \Lambda K e$ of **Eq. (28)** would decrease as in **Eq. (32)**, and e, ė → 0. Section 4.2
lists why the paper then drops the sensor: cost, mounting, noise and shock. Here the sensor reads

$$\hat F = F + b + n(t),$$

with a constant bias b and white noise n (Gaussian, standard deviation σ per axis, a new sample
every 1 ms step). The closed loop becomes $M_x \dot s + (C_x + K)\, s = E_x (b + n)$:

- **bias** acts like an uncompensated force −b: by lesson 3 it leaves the offset $e_{ee} = b/(\Lambda K)$;
- **noise** goes straight to the motors, because $\tau = J_e^T \tau_x$ contains $-J^T \hat F$. The robot's inertia
  averages it out of the position, but the motors chatter.

The app's scenario has both, b = [5, −3] N and σ = 5 N; the headless check runs them one at a time
against a clean sensor (10 s each) and measures the offset over the last second and the torque
chatter (the spread of τ's change from one 10 ms sample to the next) after the first 5 s.

**Try in the app**
- Compare the torque plots with `sensor_noise` = 0 and 5 N. Then look at the end-effector error.
- Plant tab, *sensor bias x* = 10 N: predict the offset before you look.
- Switch to the `estimated` controller (no sensor at all, lesson 5): are the torques smooth?

**Questions**
1. Why does the noise show in τ at full size but barely in e?
2. A bias of 5 N gives 2.5 cm with the paper's gains. What would you change to halve it, and what
   would that do to the noise in τ?
3. Why is a sensor bias worse than no compensation at all when the true force is zero?
"""

CLAIM = (
    "With a sensor bias b the end-effector settles at e = b/(ΛK) (within 5 %) on the moving paper "
    "trajectory, and 5 N of sensor noise makes the torques chatter more than ten times as much as a "
    "clean sensor while the end-effector stays within 5 mm of its path."
)

BIAS = (5.0, -3.0)
NOISE = 5.0
SCENARIO = Scenario(controller="measured", sensor_bias=BIAS, sensor_noise=NOISE, seed=1)


def torque_chatter(rec: Recording, after: float = 5.0) -> float:
    """Largest (over the motors) standard deviation of τ's change between samples [N m]."""
    t = rec.column("t")
    tau = rec.columns("tau_r", "tau_l", "tau_1", "tau_2")[t > after]
    return float(np.std(np.diff(tau, axis=0), axis=0).max())


def check() -> Verdict:
    """Clean, biased and noisy sensors on the paper's trajectory, 10 s each."""
    clean = run(SCENARIO, sensor_bias=(0.0, 0.0), sensor_noise=0.0, duration=10.0)
    biased = run(SCENARIO, sensor_noise=0.0, duration=10.0)
    noisy = run(SCENARIO, sensor_bias=(0.0, 0.0), duration=10.0)
    lam, K = SCENARIO.lam[0], SCENARIO.K[0]
    predicted = np.asarray(BIAS) / (lam * K)
    offset = biased.columns("e_x_ee", "e_y_ee")[-100:].mean(axis=0)
    bias_error = float(np.linalg.norm(offset - predicted) / np.linalg.norm(predicted))
    t = noisy.column("t")
    chatter_clean, chatter_noisy = torque_chatter(clean), torque_chatter(noisy)
    e_noisy = float(ee_error(noisy)[t > 5.0].max())
    measured = {
        "bias: mean e_x_ee, last 1 s [m]": float(offset[0]),
        "bias: mean e_y_ee, last 1 s [m]": float(offset[1]),
        "b/(ΛK) x [m]": float(predicted[0]),
        "b/(ΛK) y [m]": float(predicted[1]),
        "bias: |e − b/(ΛK)| / |b/(ΛK)|": bias_error,
        "bias: max |e_p|, last 1 s [m]": float(platform_error(biased)[-100:].max()),
        "clean: torque chatter [N m]": chatter_clean,
        "noise: torque chatter [N m]": chatter_noisy,
        "clean: max |e_ee| after 5 s [m]": float(ee_error(clean)[t > 5.0].max()),
        "noise: max |e_ee| after 5 s [m]": e_noisy,
    }
    conditions = {
        "runs completed": all(r.status == "ok" for r in (clean, biased, noisy)),
        "bias offset = b/(ΛK) within 5 %": bias_error < 0.05,
        "noise: torque chatter > 10× clean": chatter_noisy > 10 * chatter_clean,
        "noise: |e_ee| < 5 mm after 5 s": e_noisy < 5e-3,
    }
    return verdict(
        measured,
        conditions,
        f"the bias leaves {100 * np.linalg.norm(offset):.1f} cm (b/(ΛK) predicts "
        f"{100 * np.linalg.norm(predicted):.1f} cm); the noise multiplies the torque chatter by "
        f"{chatter_noisy / chatter_clean:.0f} while |e_ee| stays below {1000 * e_noisy:.1f} mm.",
    )


LESSON = Lesson(4, "measured_force", TITLE, TEXT, SCENARIO, CLAIM, check)

if __name__ == "__main__":
    raise SystemExit(lesson_main(LESSON))
