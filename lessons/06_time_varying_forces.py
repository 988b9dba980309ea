"""Time-varying forces: when Assumption 3 fails, F̂ lags

Theorem 2's estimator under the sine and square forces of the paper's Figs. 5 and 6.
Run `python lessons/06_time_varying_forces.py --headless` to check the claim, or without
`--headless` to open the app on this lesson.
"""

from __future__ import annotations

import math

import numpy as np

from app.cli import lesson_main
from app.lesson import Lesson, Verdict
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from lessons._common import ee_error, run, verdict

TITLE = "Time-varying forces: when Assumption 3 fails, F̂ lags"

TEXT = r"""
**Assumption 3** asks that F and Ḟ be bounded and that F become constant: $\|\dot F(t)\| \to 0$. The proof
of Theorem 2 uses it in one place, between **Eq. (39)** and **Eq. (40)**: the derivative of F̃ = F − F̂
is taken to be −dF̂/dt. For a force that keeps changing it is not, and nothing forces e → 0 any more.
(Remark 6 argues that a heavy robot is insensitive to fast disturbances; this lesson measures what
"insensitive" costs.)

What does F̂ do instead? Lesson 5 showed that, for K_f above its critical value, the estimator
(34) in the closed loop (35) behaves like a first-order filter of time constant $T = K K_f$:

$$\hat F \approx \frac{F}{1 + T\, d/dt}.$$

- A **sine** $F = F_0 \sin\omega t$ is followed with amplitude $1/\sqrt{1 + (\omega T)^2}$ and a delay
  $\mathrm{atan}(\omega T)/\omega$. The
  difference F − F̂ never dies out and pushes the end-effector off its path all the time.
- A **square** force jumps by 2F₀ at every edge: each edge restarts lesson 5's transient, which dies
  out within a few T if the half-period is long enough.

The paper does not state its sine and square forces; here both have amplitude F₀ = [50, 20] N and
period 10 s (adjustable: force period). With the paper's gains T = K·K_f = 0.5 s.

**Try in the app**
- The scenario is the sine (Fig. 5). Overlay F̂ and F: measure the delay by eye, compare with
  atan(ωT)/ω.
- Shorten the force period to 2 s, then 1 s. How do the delay, the amplitude of F̂ and the tracking
  error change?
- Switch to the square force (Fig. 6), then lower K_f to 10⁻³.

**Questions**
1. Why does a smaller K_f reduce the lag, and what limits how small you can make it? (Lessons 5, 8.)
2. The paper says the time-varying force is estimated "very quickly and with a small error". For
   which periods is that true with its gains?
3. Over a whole sine period, is the robot's tracking error larger when F is largest or when it
   changes fastest? Why?
"""

CLAIM = (
    "Under a sine force F̂ follows F like a first-order filter of time constant K·K_f — delay "
    "atan(ωKK_f)/ω and amplitude 1/√(1+(ωKK_f)²) to within 5 % — so the tracking error never "
    "vanishes; under a square force each edge starts a transient that dies out (below 1 % of its "
    "peak) before the next edge."
)

SCENARIO = Scenario(controller="estimated", trajectory="paper", force="sine", force_period=10.0, duration=30.0)


def fit_sine(t: np.ndarray, y: np.ndarray, w: float) -> tuple[float, float]:
    """Amplitude R and delay δ [s] of the least-squares fit y ≈ R sin(w(t − δ)) + c."""
    A = np.stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)], axis=1)
    a, b, _ = np.linalg.lstsq(A, y, rcond=None)[0]
    return float(np.hypot(a, b)), float(np.arctan2(-b, a) / w)


def edge_transients(rec: Recording, period: float) -> list[tuple[float, float]]:
    """(peak |e_ee|, |e_ee| just before the next edge) for each full half-period after the first."""
    t, e = rec.column("t"), ee_error(rec)
    half = period / 2
    out = []
    for k in range(1, int(t[-1] / half)):
        window = (t > k * half) & (t < (k + 1) * half)
        out.append((float(e[window].max()), float(e[window][-1])))
    return out


def check() -> Verdict:
    """Sine: fit F̂ over the second period. Square: one transient per edge."""
    period = SCENARIO.force_period
    sine = run(SCENARIO, duration=2 * period)
    square = run(SCENARIO, force="square", duration=2 * period)
    w, T = 2 * math.pi / period, SCENARIO.K[0] * SCENARIO.Kf[0]
    t = sine.column("t")
    last = t >= period
    measured: dict[str, float] = {
        "K·K_f [s]": T,
        "predicted delay atan(ωT)/ω [s]": math.atan(w * T) / w,
        "predicted amplitude ratio 1/√(1+(ωT)²)": 1 / math.sqrt(1 + (w * T) ** 2),
    }
    delay_err, amp_err = [], []
    for axis, F0 in (("x", SCENARIO.force_x), ("y", SCENARIO.force_y)):
        amp, delay = fit_sine(t[last], sine.column(f"f_{axis}_hat")[last], w)
        measured[f"sine: delay of F̂_{axis} [s]"] = delay
        measured[f"sine: amplitude of F̂_{axis} / F₀"] = amp / F0
        delay_err.append(abs(delay / measured["predicted delay atan(ωT)/ω [s]"] - 1))
        amp_err.append(abs(amp / F0 / measured["predicted amplitude ratio 1/√(1+(ωT)²)"] - 1))
    e_sine = float(ee_error(sine)[last].max())
    measured["sine: max |e_ee| over the second period [m]"] = e_sine
    edges = edge_transients(square, period)
    for k, (peak, end) in enumerate(edges, start=1):
        measured[f"square: edge at {k * period / 2:g} s: peak |e_ee| [m]"] = peak
        measured[f"square: edge at {k * period / 2:g} s: |e_ee| before the next edge [m]"] = end
    conditions = {
        "runs completed": sine.status == "ok" and square.status == "ok",
        "sine: delay = atan(ωT)/ω within 5 %": max(delay_err) < 0.05,
        "sine: amplitude = 1/√(1+(ωT)²) within 5 %": max(amp_err) < 0.05,
        "sine: the error does not vanish (> 1 cm)": e_sine > 0.01,
        "square: every edge gives a transient (> 5 cm)": min(p for p, _ in edges) > 0.05,
        "square: each dies out below 1 % of its peak": all(end < 0.01 * peak for peak, end in edges),
    }
    return verdict(
        measured,
        conditions,
        f"F̂ lags the sine by {measured['sine: delay of F̂_x [s]']:.2f} s (first-order filter: "
        f"{measured['predicted delay atan(ωT)/ω [s]']:.2f} s), so |e_ee| keeps reaching "
        f"{100 * e_sine:.1f} cm; each square edge kicks the end-effector about "
        f"{100 * max(p for p, _ in edges):.0f} cm and the transient is gone before the next edge.",
    )


LESSON = Lesson(6, "time_varying_forces", TITLE, TEXT, SCENARIO, CLAIM, check)

if __name__ == "__main__":
    raise SystemExit(lesson_main(LESSON))
