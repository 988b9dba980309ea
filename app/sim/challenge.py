"""The "Your turn" challenge: keep the end-effector near its target while someone pushes it.

The score is a pure function of recorded rows, so the live app (a rolling window of the run) and
the headless lesson (`lessons/09_your_turn.py`) score a run the same way:

    score = 100 × (time with |e_ee| ≤ bound while pushed) / (time pushed),

where "pushed" means |F| ≥ `push_threshold` and e_ee = r_d − r is the end-effector error of
Eq. (23). Each row counts for the time until the next row (the last one for the median spacing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.sim.recorder import COLUMN_INDEX, Recording

#: Default bound on the end-effector error |e_ee| [m].
DEFAULT_BOUND = 0.02
#: A force below this [N] does not count as a push (a hand resting on the handle).
PUSH_THRESHOLD = 5.0


@dataclass(frozen=True)
class ChallengeScore:
    """How well the end-effector was held while it was pushed."""

    bound: float  #: the error bound [m]
    pushed_time: float  #: time with |F| >= push_threshold [s]
    inside_time: float  #: part of pushed_time with |e_ee| <= bound [s]
    max_error: float  #: max |e_ee| while pushed [m] (0 if never pushed)
    rms_error: float  #: RMS |e_ee| while pushed [m] (0 if never pushed)
    max_force: float  #: max |F| over the rows [N]

    @property
    def fraction(self) -> float:
        """inside_time / pushed_time (0 before the first push)."""
        return self.inside_time / self.pushed_time if self.pushed_time > 0 else 0.0

    @property
    def score(self) -> float:
        """Percent of the pushed time spent inside the bound, 0-100."""
        return 100.0 * self.fraction

    def describe(self) -> str:
        """One line for the app's panel or a terminal."""
        if self.pushed_time <= 0:
            return f"Score: - (push the end-effector; keep |e| ≤ {100 * self.bound:.1f} cm)"
        return (
            f"Score: {self.score:.0f}/100 · inside {100 * self.bound:.1f} cm for {self.inside_time:.1f} of "
            f"{self.pushed_time:.1f} s pushed · max |e| = {100 * self.max_error:.1f} cm · "
            f"max |F| = {self.max_force:.0f} N"
        )


def _row_weights(t: np.ndarray) -> np.ndarray:
    """Time each row stands for: the gap to the next row; the last row gets the median gap."""
    if t.size < 2:
        return np.zeros(t.size)
    gaps = np.diff(t)
    return np.append(gaps, np.median(gaps))


def challenge_score(
    rows: Recording | np.ndarray, bound: float = DEFAULT_BOUND, push_threshold: float = PUSH_THRESHOLD
) -> ChallengeScore:
    """Score recorded rows (a Recording, or an array of rows in `COLUMNS` order).

    Args:
        rows: the run, or any window of it (the live app passes its rolling window).
        bound: the error bound on |e_ee| [m], > 0.
        push_threshold: |F| [N] from which the end-effector counts as pushed, >= 0.
    """
    if not bound > 0 or not push_threshold >= 0:
        raise ValueError(f"bound must be > 0 and push_threshold >= 0, got {bound}, {push_threshold}")
    data = rows.data if isinstance(rows, Recording) else np.asarray(rows, dtype=float)
    if data.ndim != 2 or data.shape[1] != len(COLUMN_INDEX):
        raise ValueError(f"rows must be (n, {len(COLUMN_INDEX)}) in COLUMNS order, got shape {data.shape}")

    def col(name: str) -> np.ndarray:
        return data[:, COLUMN_INDEX[name]]

    weights = _row_weights(col("t"))
    force = np.hypot(col("f_x"), col("f_y"))
    error = np.hypot(col("e_x_ee"), col("e_y_ee"))
    pushed = force >= push_threshold
    w = weights[pushed]
    e = error[pushed]
    pushed_time = float(w.sum())
    return ChallengeScore(
        bound=bound,
        pushed_time=pushed_time,
        inside_time=float(w[e <= bound].sum()),
        max_error=float(e.max()) if e.size else 0.0,
        rms_error=float(np.sqrt(np.sum(w * e**2) / pushed_time)) if pushed_time > 0 else 0.0,
        max_force=float(force.max()) if force.size else 0.0,
    )
