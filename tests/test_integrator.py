"""RK4 closed loop against a tight variable-step solver; force edges; stop reasons."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from app.errors import ConfigError
from app.sim import closed_loop as cl
from app.sim.forces import SquareForce
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation


def _reference_solution(sim: Simulation, t_end: float, t_eval: np.ndarray) -> np.ndarray:
    """solve_ivp (DOP853, rtol 1e-11) on the same closed-loop right-hand side, restarted at force edges."""
    bias = np.asarray(sim.scenario.sensor_bias, dtype=float)

    def rhs(t: float, y: np.ndarray, a: float, b: float) -> np.ndarray:
        t_in = min(max(t, a + 1e-12), b - 1e-12)  # read a piecewise force on this interval's side
        X, dX, ddX = sim.reference.sample(np.array([t]))
        F = sim.force.sample(np.array([t_in]))[0]
        y_dot, _ = cl.closed_loop_derivative(y, np.stack([X[0], dX[0], ddX[0]]), F, F + bias, sim.law, sim.plant)
        return y_dot

    nodes = np.concatenate([[0.0], sim.force.breakpoints(0.0, t_end), [t_end]])
    y = sim.y.copy()
    out = np.empty((t_eval.size, y.size))
    for a, b in itertools.pairwise(nodes):
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-11, atol=1e-11, dense_output=True, args=(a, b))
        assert sol.success
        sel = (t_eval >= a) & ((t_eval < b) | (b == t_end))
        out[sel] = sol.sol(t_eval[sel]).T
        y = sol.y[:, -1]
    return out


@pytest.mark.parametrize(
    ("controller", "force", "period"),
    [("adaptive", "sine", 4.0), ("estimated", "square", 1.23)],
)
def test_rk4_matches_tight_variable_step_solver(controller: str, force: str, period: float) -> None:
    sc = Scenario(controller=controller, force=force, force_period=period, duration=4.0)
    sim = Simulation(sc)
    ref_sim = Simulation(sc)
    rec = sim.run()
    t = rec.column("t")
    y_ref = _reference_solution(ref_sim, 4.0, t[::50])
    q_rk4 = rec.columns("x_c", "y_c", "phi", "theta_r", "theta_l", "theta_1", "theta_2")[::50]
    F_hat = rec.columns("f_x_est", "f_y_est")[::50]
    assert np.abs(q_rk4 - y_ref[:, :7]).max() < 1e-6
    assert np.abs(F_hat - y_ref[:, 11:13]).max() < 1e-5


def test_square_edges_split_the_step() -> None:
    sim = Simulation(Scenario(controller="estimated", force="square", force_period=1.0005))
    starts, hs, ends = sim._plan(500, 2)  # edge at 0.50025 s, inside step [0.500, 0.501)
    assert np.isclose(hs.sum(), 2e-3)
    assert len(hs) == 3
    assert ends.tolist() == [-1, 501, 502]  # the first sub-step ends at the edge, not at a step
    assert np.any(np.isclose(starts, 0.50025))
    _refs, forces, _ = sim._inputs(starts, hs)
    # every stage of a sub-step reads the force of its own side of the edge
    for i in range(len(hs)):
        assert np.all(forces[i] == forces[i, 0])
    assert forces[0, 0, 0] == 50.0 and forces[1, 0, 0] == -50.0


def test_square_force_values() -> None:
    f = SquareForce((3.0, -1.0), period=2.0)
    vals = f.sample(np.array([0.0, 0.5, 0.999, 1.0, 1.5, 2.0]))
    assert np.allclose(vals[:, 0], [3, 3, 3, -3, -3, 3])
    assert np.allclose(f.breakpoints(0.0, 2.5), [1.0, 2.0])
    assert f.breakpoints(0.1, 0.9).size == 0


def test_divergent_gain_stops_with_a_reason_and_no_nan_rows() -> None:
    sim = Simulation(Scenario(controller="estimated", K=(1e7,), duration=2.0))
    rec = sim.run()
    assert rec.status == "diverged"
    assert "diverged" in rec.message and "dt" in rec.message
    assert np.all(np.isfinite(rec.data))
    assert rec.column("t")[-1] < 2.0


def test_divergence_from_a_stretched_arm_blames_the_arm_not_the_gains() -> None:
    rec = Simulation(Scenario(controller="none", force_x=150.0, force_y=150.0, duration=12.0)).run()
    assert rec.status == "diverged", rec.message
    assert "nearly singular" in rec.message and "too stiff" not in rec.message


def test_divergence_with_a_tiny_estimator_gain_blames_k_f() -> None:
    rec = Simulation(Scenario(controller="estimated", Kf=(1e-7,), duration=1.0)).run()
    assert rec.status == "diverged"
    assert "K_f = 1e-07 is too small" in rec.message and "raise K_f above 2e-07" in rec.message
    assert "K = 100 " not in rec.message and "K_u" not in rec.message


def test_divergence_with_a_stiff_k_names_rk4s_limit_only() -> None:
    """Lesson 8's K = 3000: K is named with the limit that lesson measures; the estimators are not blamed."""
    rec = Simulation(Scenario(K=(3000.0,), duration=1.0)).run()
    assert rec.status == "diverged"
    assert "K = 3000 is too stiff" in rec.message and "lower K below 1824" in rec.message
    assert "K_f" not in rec.message and "K_u" not in rec.message


def test_divergence_with_no_stiff_gain_says_so() -> None:
    rec = Simulation(Scenario(Ku=(1e-6,), duration=1.0)).run()
    assert rec.status == "diverged"
    assert "No gain is beyond what RK4 can follow" in rec.message and "K_u = 1e-06" in rec.message


def test_singular_pose_is_refused_at_reset_and_named_in_a_run() -> None:
    with pytest.raises(ConfigError, match="singular"):
        Simulation(Scenario(q0=(0, 0, np.pi / 2, 0, 0, np.pi / 4, 0.0)))
    sim = Simulation(Scenario(controller="none", singular_sin=0.2, duration=30.0))
    rec = sim.run()  # without compensation the force stretches the arm towards theta_2 = 0
    assert rec.status == "singular"
    assert "stretched" in rec.message and "theta_2" in rec.message
    assert np.all(np.isfinite(rec.data))


def test_joint_limit_state_is_detected() -> None:
    sim = Simulation(Scenario())
    y = sim.y.copy()
    y[5] = 3.2  # beyond the URDF's +3.0 rad
    assert cl.check_state(y, sim.limits) == cl.STATUS_JOINT_LIMIT
    y[5] = 0.3
    y[9] = np.nan
    assert cl.check_state(y, sim.limits) == cl.STATUS_NONFINITE


def test_live_update_keeps_state_and_reset_restores() -> None:
    sim = Simulation(Scenario(controller="estimated"))
    sim.advance(500)
    y_before = sim.y.copy()
    sim.update(sim.scenario.replace(Kf=(1e-2,)))
    assert np.array_equal(sim.y, y_before) and sim.law.Kf[0] == 1e-2
    sim.reset()
    assert sim.t == 0.0 and np.allclose(sim.y[:7], sim.scenario.q0) and len(sim.recorder) == 1


@pytest.mark.parametrize("controller", ["none", "measured", "estimated", "adaptive"])
def test_rows_logged_in_the_loop_equal_the_outputs_of_their_state(controller: str) -> None:
    """Every row rk4_steps logs is closed_loop_outputs of the state it logs, bit for bit.

    The loop reuses one workspace for all stages and rows (and passes it without reference counts);
    a row computed from stale or freed scratch would differ here.
    """
    sc = Scenario(controller=controller, force="sine", sensor_bias=(0.5, -0.3), sensor_noise=0.2)
    sim = Simulation(sc)
    n = 300
    starts, hs, _ = sim._plan(0, n)
    refs, forces, sensors = sim._inputs(starts, hs)
    log_after = np.zeros(n, dtype=bool)
    log_after[::7] = True
    _, done, status, rows, n_rows, _ = cl.rk4_steps(
        sim.y, hs, refs, forces, sensors, log_after, sim.law, sim.plant, sim.limits
    )
    assert (done, status, n_rows) == (n, cl.STATUS_OK, log_after.sum())
    col = {name: i for i, name in enumerate(cl.OUTPUT_COLUMNS)}
    for row, i in zip(rows, np.flatnonzero(log_after), strict=True):
        state = np.zeros(cl.N_STATE)
        state[cl.Q] = row[col["x_c"] : col["theta_2"] + 1]
        state[cl.ETA] = row[col["theta_r_dot"] : col["theta_2_dot"] + 1]
        state[cl.F_HAT] = row[col["f_x_est"] : col["f_y_est"] + 1]
        state[cl.PSI_HAT] = row[col["m_c_hat"] : col["I_2_hat"] + 1] if sim.law.adapts else sim.y[cl.PSI_HAT]
        expected = cl.closed_loop_outputs(state, refs[i, 2], forces[i, 2], sensors[i, 2], sim.law, sim.plant)
        np.testing.assert_array_equal(row, expected)


@pytest.mark.parametrize("controller", ["none", "adaptive"])
def test_the_compiled_loop_allocates_per_call_never_per_step(controller: str) -> None:
    """#20: the fast path writes every stage into one workspace; an array made per stage would show here.

    numba's own allocation counters (not a clock): a 1000-step call allocates exactly what a
    10-step call does (the workspace, the returned arrays), whatever the machine or its load.
    """
    import importlib

    from numba.core.runtime import rtsys

    _nrt_python = importlib.import_module("numba.core.runtime._nrt_python")  # the counters' switch

    sim = Simulation(Scenario(controller=controller))
    sim.advance(10)  # compiled or loaded from the cache
    was_enabled = _nrt_python.memsys_stats_enabled()
    _nrt_python.memsys_enable_stats()
    try:
        counts = []
        for n in (10, 1000):
            starts, hs, _ends = sim._plan(0, n)
            refs, forces, sensors = sim._inputs(starts, hs)
            before = rtsys.get_allocation_stats()
            out = cl.rk4_steps(sim.y, hs, refs, forces, sensors, np.zeros(n, bool), sim.law, sim.plant, sim.limits)
            after = rtsys.get_allocation_stats()
            assert out[1] == n and out[2] == cl.STATUS_OK
            counts.append((after.alloc - before.alloc, after.mi_alloc - before.mi_alloc))
    finally:
        if not was_enabled:
            _nrt_python.memsys_disable_stats()
    assert counts[0] == counts[1], f"allocations grow with the steps: {counts} for 10 and 1000 steps"
    assert 0 < counts[0][0] < 100


def test_the_rk4_stage_runs_without_numbas_runtime() -> None:
    """#20: every kernel of a stage is compiled without reference counts (the fast path), and cannot allocate."""
    import numba

    from app.control import laws
    from app.model import linalg, planar

    stage = [cl._integrate, cl.rk4_step_into, cl.derivative_into, cl.check_state, cl.outputs_into, cl.lyapunov]
    stage += [planar.body_kinematics_into, planar.forward_dynamics_into, planar.nullspace_velocity_into]
    stage += [laws.control_law_into, linalg.matvec_into, linalg.solve_spd_into, linalg.put_into]
    slow = [k.py_func.__name__ for k in stage if k.targetoptions.get("_nrt") is not False]
    assert not slow, f"compiled with numba's runtime (reference counts on every array passed): {slow}"

    @linalg.stage_kernel()
    def allocates(x):  # type: ignore[no-untyped-def]
        return (x * 2.0).sum()  # an array expression: a temporary array

    with pytest.raises(numba.core.errors.NumbaError, match="NRT required"):
        allocates(np.ones(3))
