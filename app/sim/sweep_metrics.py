"""What a sweep keeps of each run: error norms, when F_hat settled, and the controller's claim.

The summaries and claims are `mm-lab run`'s own (imported here only, so the sweep has one door
into them).
"""

from __future__ import annotations

import numpy as np

from app.sim.claims import Tolerances, convergence, summarize
from app.sim.recorder import Recording

__all__ = ["METRICS", "Metrics", "Tolerances", "f_settle", "run_metrics"]

#: The numeric results of a run, in the order of the sweep table's columns.
METRICS: tuple[str, ...] = ("e_ee_final", "e_ee_rms", "e_ee_max_tail", "f_err_final", "f_settle")

#: One run's results: METRICS (None: undefined, e.g. F_hat never settled) and `converged`.
Metrics = dict[str, float | bool | None]


def f_settle(t: np.ndarray, f_err: np.ndarray, tol: float) -> float | None:
    """The first logged time after which |F - F_hat| stays <= tol to the end; None if it never does."""
    above = np.flatnonzero(f_err > tol)
    if above.size == 0:
        return float(t[0])
    if above[-1] == t.size - 1:
        return None
    return float(t[above[-1] + 1])


def run_metrics(rec: Recording, tol: Tolerances) -> Metrics:
    """The sweep row's numbers for one recording; f_settle is None for a run that stopped early."""
    summary = summarize(rec)
    t = rec.column("t")
    e_ee = np.hypot(rec.column("e_x_ee"), rec.column("e_y_ee"))
    f_err = np.hypot(rec.column("f_x") - rec.column("f_x_hat"), rec.column("f_y") - rec.column("f_y_hat"))
    tail = t >= t[-1] - tol.window
    return {
        "e_ee_final": summary["final_e_ee"],
        "e_ee_rms": summary["rms_e_ee"],
        "e_ee_max_tail": float(e_ee[tail].max()),
        "f_err_final": summary["final_force_error"],
        "f_settle": f_settle(t, f_err, tol.force) if rec.status == "ok" else None,
        "converged": all(c.passed for c in convergence(rec, tol)),
    }
