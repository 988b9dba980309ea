"""The compiled closed loop equals the paper's equations evaluated term by term with pinocchio."""

from __future__ import annotations

import numpy as np
import pytest

from app.sim import closed_loop as cl
from app.sim.reference_loop import ReferenceLoop
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation


@pytest.mark.parametrize(
    "scenario",
    [
        Scenario(controller="none"),
        Scenario(controller="measured", sensor_bias=(3.0, -2.0), force="sine", force_period=3.0),
        Scenario(controller="estimated", payload=1.5, param_scale=1.2),
        Scenario(controller="adaptive", trajectory="exciting", lam=(1, 2, 3, 4), K=(50, 80, 120, 90)),
        Scenario(controller="adaptive", trajectory="circle", Kf=(1e-2, 3e-3), Ku=(1, 2, 3, 4, 5, 6, 7, 8)),
    ],
    ids=["none", "measured-bias-sine", "estimated-payload", "adaptive-exciting", "adaptive-circle"],
)
def test_compiled_derivative_equals_pinocchio_formulas(scenario: Scenario) -> None:
    sim = Simulation(scenario)
    ref = ReferenceLoop(scenario, sim.robot)
    rng = np.random.default_rng(7)
    for _ in range(6):
        y = np.zeros(cl.N_STATE)
        y[:7] = rng.uniform(-2, 2, 7)
        y[6] = rng.choice([-1, 1]) * rng.uniform(0.3, 2.8)
        y[7:11] = rng.normal(0, 1.5, 4)
        y[11:13] = rng.normal(0, 20, 2)
        y[13:21] = rng.normal(0, 2, 8)
        t = float(rng.uniform(0, 30))
        X, dX, ddX = sim.reference.sample(np.array([t]))
        F = sim.force.sample(np.array([t]))[0]
        sensor = F + np.asarray(scenario.sensor_bias)
        y_dot, _ = cl.closed_loop_derivative(y, np.stack([X[0], dX[0], ddX[0]]), F, sensor, sim.law, sim.plant)
        expected = ref.derivative(t, y)
        assert np.allclose(y_dot, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
        row = cl.closed_loop_outputs(y, np.stack([X[0], dX[0], ddX[0]]), F, sensor, sim.law, sim.plant)
        assert np.isclose(row[cl.OUTPUT_COLUMNS.index("V")], ref.lyapunov(t, y), rtol=1e-9)
