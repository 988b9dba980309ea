"""Each controller's claim on the paper's scenario (section 5), with tolerances that bite."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import TABLE_2_PSI

from app.model.parameters import PSI_NAMES
from app.sim.claims import convergence, summarize
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation


def _run(**kw: object) -> Recording:
    return Simulation(Scenario(**kw)).run()  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def runs() -> dict[str, Recording]:
    return {c: _run(controller=c) for c in ("none", "measured", "estimated", "adaptive")}


def _err(rec: Recording, which: str) -> np.ndarray:
    return np.hypot(rec.column(f"e_x_{which}"), rec.column(f"e_y_{which}"))


def test_theorem1_measured_force_tracking_converges(runs: dict[str, Recording]) -> None:
    rec = runs["measured"]
    assert rec.status == "ok"
    assert _err(rec, "ee")[-1] < 1e-8 and _err(rec, "p")[-1] < 1e-8
    # V (28) is non-increasing along the closed loop (32), up to integration round-off.
    V = rec.column("V")
    assert np.all(np.diff(V) <= 1e-9 * max(V[0], 1.0))
    assert np.allclose(rec.columns("f_x_hat", "f_y_hat"), [50.0, 20.0])


def test_theorem2_force_estimate_converges(runs: dict[str, Recording]) -> None:
    rec = runs["estimated"]
    F_hat = rec.columns("f_x_hat", "f_y_hat")
    assert np.abs(F_hat[-1] - [50.0, 20.0]).max() < 1e-6
    assert _err(rec, "ee")[-1] < 1e-8 and _err(rec, "p")[-1] < 1e-8
    assert np.all(F_hat[0] == 0.0)
    V = rec.column("V")  # (36): includes 1/2 F~^T K_f F~
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    assert all(c.passed for c in convergence(rec))


def test_theorem3_tracks_and_settles_but_psi_is_not_identified(runs: dict[str, Recording]) -> None:
    rec = runs["adaptive"]
    assert rec.status == "ok"
    assert _err(rec, "ee")[-1] < 2e-3 and _err(rec, "p")[-1] < 5e-3
    psi = rec.columns(*(f"{n}_hat" for n in PSI_NAMES))
    assert np.all(psi[0] == 0.0)
    assert np.all(np.isfinite(psi)) and np.abs(psi).max() < 5.0  # bounded
    t = rec.column("t")
    last = t >= t[-1] - 2.0
    assert np.abs(psi[last][-1] - psi[last][0]).max() / 2.0 < 0.01  # Psi_hat_dot -> 0
    # The honest result: Psi_hat settles far from Psi (m_c is 17.25 kg, its estimate stays near 0).
    assert abs(psi[-1, 0] - TABLE_2_PSI[0]) > 0.5 * TABLE_2_PSI[0]
    assert np.abs(rec.columns("f_x_hat", "f_y_hat")[-1] - [50.0, 20.0]).max() < 1.0
    V = rec.column("V")  # (47)
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    assert all(c.passed for c in convergence(rec))


@pytest.mark.parametrize(("lam", "K"), [(2.0, 100.0), (4.0, 50.0), (1.0, 400.0)])
def test_no_compensation_offset_matches_closed_loop_prediction(lam: float, K: float) -> None:
    """Without F_hat, M_x s_dot + (C_x + K) s = -E_x F. Holding still, s = Lambda e at rest: e = -F / (Lambda K)."""
    rec = _run(controller="none", trajectory="hold", lam=(lam,), K=(K,), duration=20.0)
    assert rec.status == "ok"
    e = rec.columns("e_x_ee", "e_y_ee", "e_x_p", "e_y_p")[-1]
    predicted = -np.array([50.0, 20.0]) / (lam * K)
    assert np.allclose(e[:2], predicted, rtol=1e-3)
    assert np.abs(e[2:]).max() < 1e-6  # the force enters the end-effector rows only (E_x = [I; 0])


def test_no_compensation_on_the_paper_trajectory(runs: dict[str, Recording]) -> None:
    """Moving, C_x s and M_x s_dot add to K s; near the stretched arm they are not small (15 %)."""
    rec = runs["none"]
    assert rec.status == "ok"
    t = rec.column("t")
    steady = t > 20.0
    e = rec.columns("e_x_ee", "e_y_ee")[steady].mean(axis=0)
    predicted = -np.array([50.0, 20.0]) / (2.0 * 100.0)
    assert np.allclose(e, predicted, rtol=0.15)
    rms = lambda x: float(np.sqrt(np.mean(x**2)))  # noqa: E731
    assert rms(_err(rec, "p")[steady]) < 0.2 * rms(_err(rec, "ee")[steady])  # the platform task is less disturbed
    assert summarize(rec)["final_e_ee"] > 0.2


def test_measured_with_sensor_noise_and_bias_degrades_tracking() -> None:
    clean = _run(controller="measured", duration=10.0)
    biased = _run(controller="measured", duration=10.0, sensor_bias=(5.0, 0.0))
    noisy = _run(controller="measured", duration=10.0, sensor_noise=5.0, seed=1)
    # a bias b leaves the offset b / (Lambda K) (a wrong F_hat acts like an uncompensated force)
    e_bias = biased.columns("e_x_ee", "e_y_ee")[-100:].mean(axis=0)
    assert np.allclose(e_bias, [5.0 / 200.0, 0.0], atol=2e-3)
    assert _err(noisy, "ee")[-300:].std() > 10 * _err(clean, "ee")[-300:].std()
    tau_noise = np.abs(np.diff(noisy.column("tau_1"))).mean()
    tau_clean = np.abs(np.diff(clean.column("tau_1"))).mean()
    assert tau_noise > 5 * tau_clean


def test_payload_unknown_to_estimated_controller_is_absorbed_into_force_estimate() -> None:
    rec = _run(controller="estimated", payload=2.0, force="none", duration=30.0)
    assert rec.status == "ok"
    assert _err(rec, "ee")[-1] < 0.05  # bounded: a payload is not a constant force, F_hat compensates part


def test_torque_limit_is_respected() -> None:
    rec = _run(controller="estimated", duration=3.0, torque_limit=20.0)
    tau = rec.columns("tau_r", "tau_l", "tau_1", "tau_2")
    assert np.abs(tau).max() <= 20.0 + 1e-12
    unlimited = _run(controller="estimated", duration=3.0)
    assert np.abs(unlimited.columns("tau_r", "tau_l", "tau_1", "tau_2")).max() > 20.0
