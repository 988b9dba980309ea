"""What a run achieved and what its controller claims: summaries and convergence criteria (--assert-converged)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from app.control.controllers import ControllerSpec, ForceSource, controller_spec, is_controller_file
from app.model.parameters import PSI_NAMES
from app.sim.forces import recorded_force
from app.sim.recorder import Recording


@dataclass(frozen=True)
class Tolerances:
    """What 'converged' means for --assert-converged, judged over the run's last `window` seconds."""

    position: float = 5e-3  #: max |e| of the end-effector and of the platform point [m]
    force: float = 1.0  #: max |F - F_hat| when the force is constant (Assumption 3) [N]
    psi_rate: float = 0.05  #: max |dPsi_hat/dt| per parameter (Theorem 3: Psi_hat settles) [SI/s]
    window: float = 2.0  #: final window the criteria are judged on [s]


@dataclass(frozen=True)
class Criterion:
    """One checked claim."""

    name: str
    value: float
    tolerance: float
    passed: bool
    yes_no: bool = False  #: a check without a number (value 0 or 1)

    def describe(self) -> str:
        """'name = value (<= tol): PASS', or 'name: PASS' for a yes/no check."""
        verdict = "PASS" if self.passed else "FAIL"
        if self.yes_no:
            return f"{self.name}: {verdict}"
        return f"{self.name} = {self.value:.3g} (<= {self.tolerance:g}): {verdict}"


def _norms(rec: Recording, x: str, y: str) -> np.ndarray:
    return np.hypot(rec.column(x), rec.column(y))


def summarize(rec: Recording) -> dict[str, Any]:
    """Final and RMS errors, force-estimation error, final Psi_hat, torques, status."""
    t = rec.column("t")
    e_ee, e_p = _norms(rec, "e_x_ee", "e_y_ee"), _norms(rec, "e_x_p", "e_y_p")
    f_err = _norms_diff(rec)
    psi_hat = rec.columns(*(f"{n}_hat" for n in PSI_NAMES))
    tau = rec.columns("tau_r", "tau_l", "tau_1", "tau_2")
    tau = tau[np.isfinite(tau).all(axis=1)]  # a controller file's failed call leaves NaN in its row
    return {
        "status": rec.status,
        "message": rec.message,
        "t_end": float(t[-1]),
        "final_e_ee": float(e_ee[-1]),
        "final_e_p": float(e_p[-1]),
        "rms_e_ee": float(np.sqrt(np.mean(e_ee**2))),
        "rms_e_p": float(np.sqrt(np.mean(e_p**2))),
        "max_e_ee": float(e_ee.max()),
        "final_force_error": float(f_err[-1]),
        "rms_force_error": float(np.sqrt(np.mean(f_err**2))),
        "final_f_hat": [float(v) for v in rec.columns("f_x_hat", "f_y_hat")[-1]],
        "final_psi_hat": {n: float(v) for n, v in zip(PSI_NAMES, psi_hat[-1], strict=False)},
        "max_abs_tau": [float(v) for v in np.abs(tau).max(axis=0)] if len(tau) else [0.0] * 4,
        "min_abs_sin_theta_2": float(np.abs(np.sin(rec.column("theta_2"))).min()),
        "V_start": float(rec.column("V")[0]),
        "V_end": float(rec.column("V")[-1]),
    }


def _norms_diff(rec: Recording) -> np.ndarray:
    return np.hypot(rec.column("f_x") - rec.column("f_x_hat"), rec.column("f_y") - rec.column("f_y_hat"))


def recorded_spec(rec: Recording) -> ControllerSpec:
    """The recording's controller; a file's read back from a CSV claims tracking only (it is never loaded)."""
    if rec.spec is not None:
        return rec.spec
    name = str(rec.scenario["controller"])
    if is_controller_file(name):
        return ControllerSpec(name, ForceSource.NONE, False, name, "a controller file", from_file=True)
    return controller_spec(name)


def convergence(rec: Recording, tol: Tolerances | None = None) -> list[Criterion]:
    """The claim of the recording's controller, criterion by criterion.

    none: the run stays bounded (no claim of convergence; the paper shows it fails to track), and
    e -> 0 when no force acts. measured (Th. 1): e -> 0 for any force when the sensor is exact,
    bounded otherwise. estimated (Th. 2): e -> 0 and, for a constant force, F_hat -> F.
    adaptive (Th. 3): e -> 0, Psi_hat settles and, for a constant force, F_hat -> F.
    For a sine or square force Assumption 3 (F_dot -> 0) fails and Theorems 2 and 3 claim only that
    every signal stays bounded: the run must complete, nothing more is asserted.
    A student's controller file claims tracking, plus F_hat -> F when it returns F_hat and
    settling Psi_hat when it returns psi_hat (for a steady force, as Theorems 2 and 3).
    """
    tol = tol or Tolerances()
    sc = rec.scenario
    t = rec.column("t")
    last = t >= t[-1] - tol.window
    out = [
        Criterion("run completed (status ok)", 0.0 if rec.status == "ok" else 1.0, 0.0, rec.status == "ok", yes_no=True)
    ]
    spec = recorded_spec(rec)
    estimates = spec.force_source == ForceSource.ESTIMATE
    profile = recorded_force(sc)
    since = profile.steady_from() if profile is not None else None
    steady = since is not None and since <= t[-1] - tol.window  # constant over the whole final window
    exact_force = (
        spec.force_source == ForceSource.SENSOR
        and not any(sc.get("sensor_bias", (0, 0)))
        and not sc.get("sensor_noise", 0)
    )
    # Theorem 1 needs no Assumption 3: a perfect sensor gives e -> 0 for any bounded F. Without
    # compensation tracking converges only when nothing pushes.
    unpushed = steady and profile is not None and not np.any(profile.sample(t[last]))
    tracks = (spec.force_source == ForceSource.NONE and unpushed) or exact_force
    if not tracks and (not (estimates or spec.from_file) or not steady):
        return out
    e_ee = float(_norms(rec, "e_x_ee", "e_y_ee")[last].max())
    e_p = float(_norms(rec, "e_x_p", "e_y_p")[last].max())
    out.append(Criterion("max |e_ee| in final window [m]", e_ee, tol.position, e_ee <= tol.position))
    out.append(Criterion("max |e_p| in final window [m]", e_p, tol.position, e_p <= tol.position))
    if estimates and steady:
        f_err = float(_norms_diff(rec)[last].max())
        out.append(Criterion("max |F - F_hat| in final window [N]", f_err, tol.force, f_err <= tol.force))
    if spec.adapts_parameters:
        psi = rec.columns(*(f"{n}_hat" for n in PSI_NAMES))[last]
        dt_rows = np.diff(t[last])
        ok = dt_rows > 0
        rates = np.abs(np.diff(psi, axis=0))[ok] / dt_rows[ok][:, None]
        rate = float(rates.max()) if rates.size else 0.0
        out.append(Criterion("max |dPsi_hat/dt| in final window", rate, tol.psi_rate, rate <= tol.psi_rate))
    return out
