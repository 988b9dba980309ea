"""The controller file's loop (#20 item 3): its compiled stage and row, what obs guarantees, its returns."""

from __future__ import annotations

import importlib
import textwrap
from pathlib import Path

import numpy as np
import pytest

from app.control import obs_buffer
from app.control.controllers import ForceSource
from app.control.student import Command
from app.model import linalg, planar, task_space
from app.sim import closed_loop as cl
from app.sim import controller_files, student_row, student_stage
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.sim.student_loop import record_row

ROOT = Path(__file__).resolve().parents[1]
THEOREM_2 = ROOT / "lessons" / "exercises" / "solutions" / "05_force_estimation.py"
FIELDS = {"duration": 1.0, "force": "square", "force_period": 0.5}


def _theorem_2_then(tmp_path: Path, after: str, returns: str = "out") -> Path:
    """The Theorem 2 solution whose control(obs) runs `after` before it returns `returns`."""
    path = tmp_path / "ctrl.py"
    path.write_text(
        THEOREM_2.read_text()
        + textwrap.dedent(
            """
            import numpy as np

            _law = control
            SEEN = []


            def control(obs):
                out = _law(obs)
            """
        )
        + textwrap.indent(textwrap.dedent(after), "    ")
        + f"    return {returns}\n"
    )
    controller_files.trust(path)
    return path


def _same_as_the_builtin(path: Path) -> None:
    rec = Simulation(Scenario(controller=str(path), **FIELDS)).run()  # type: ignore[arg-type]
    ref = Simulation(Scenario(controller="estimated", **FIELDS)).run()  # type: ignore[arg-type]
    assert rec.status == ref.status == "ok", rec.message
    assert rec.data.shape == ref.data.shape
    assert np.abs(rec.data - ref.data).max() < 1e-9
    assert np.abs(rec.column("tau_1")).max() > 1.0


def test_a_file_that_scribbles_over_every_obs_array_changes_nothing_but_its_obs(tmp_path: Path) -> None:
    """Each obs is fresh: writing NaN into all it holds (its buffer too) after the law reaches neither the
    run nor the next obs, and arrays kept from a previous call still hold what that call saw."""
    after = """
    for old, kept in SEEN:  # the previous call's arrays are untouched by the stages since
        assert np.array_equal(old, kept, equal_nan=True)
    out = {k: np.array(v) for k, v in out.items()}  # F_hat is obs.state: keep what the law returned
    for name in ("q", "eta_dot", "X", "X_dot", "J_e", "J_e_dot", "state", "M_x", "C_x"):
        getattr(obs, name)[...] = np.nan
    obs.regressor(obs.Xd, obs.Xd)[...] = np.nan
    obs.q.base[...] = np.nan  # the whole buffer behind this obs
    SEEN[:] = [(obs.q, obs.q.copy()), (obs.state, obs.state.copy())]
    obs.X = obs.J_e = None  # rebinding is this obs's business too
    """
    _same_as_the_builtin(_theorem_2_then(tmp_path, after))


@pytest.mark.parametrize(
    "returns",
    [
        # read-only, strided and list returns, a column F_hat: each converts, none compiles anew
        "{'tau': _ro(out['tau']), 'state_dot': list(out['state_dot']), 'F_hat': out['F_hat'].reshape(2, 1)}",
        "{'tau': np.repeat(out['tau'], 2)[::2], 'state_dot': _ro(out['state_dot']), 'F_hat': _ro(out['F_hat'])}",
        "types.SimpleNamespace(**out)",
    ],
)
def test_returns_of_any_float_layout_reproduce_the_builtin(tmp_path: Path, returns: str) -> None:
    after = """
    import types

    def _ro(a):
        a = np.array(a)
        a.flags.writeable = False
        return a
    """
    _same_as_the_builtin(_theorem_2_then(tmp_path, after, returns))


@pytest.mark.parametrize("value", ["state_dot", "F_hat", "tau"])
def test_a_non_finite_array_names_the_value_and_keeps_the_rows(tmp_path: Path, value: str) -> None:
    after = f"""
    if obs.t > 0.3:
        out["{value}"] = out["{value}"] * np.nan  # a float array (the compiled check's case)
    """
    rec = Simulation(Scenario(controller=str(_theorem_2_then(tmp_path, after)), duration=1.0)).run()
    assert rec.status == "controller_error" and f"a non-finite {value}" in rec.message, rec.message
    assert 0.29 < rec.column("t")[-1] < 0.31 and np.isfinite(rec.column("tau_1")[:-1]).all()


def test_the_compiled_row_is_the_recorder_row() -> None:
    """student_row.row_into against record_row (the compiled loop's closed_loop_outputs), bit for bit."""
    sim = Simulation(Scenario(controller="none", torque_limit=20.0))
    student_row.compiled()
    ws = student_row.workspace(sim.law, sim.plant)
    rng = np.random.default_rng(7)
    for force, psi in [(True, True), (True, False), (False, True), (False, False)]:
        w = np.concatenate([sim.y[:7] + 0.1 * rng.normal(size=7), rng.normal(size=4), rng.normal(size=10)])
        ref, F, F_sensor = rng.normal(size=(3, 4)), rng.normal(size=2), rng.normal(size=2)
        tau, F_hat, psi_hat = 50.0 * rng.normal(size=4), rng.normal(size=2), rng.normal(size=8)
        cmd = Command(tau, w[11:], F_hat if force else None, psi_hat if psi else None)
        expected = record_row(sim.law, sim.plant, w, ref, F, F_sensor, cmd)
        row = np.empty(len(cl.OUTPUT_COLUMNS))
        source = int(ForceSource.ESTIMATE if force else ForceSource.NONE)
        F_or_0, psi_or_0 = (F_hat if force else np.zeros(2)), (psi_hat if psi else np.zeros(8))
        student_row.row_into(ws, w, ref, F, F_sensor, tau, F_or_0, psi_or_0, source, psi, row)
        np.testing.assert_array_equal(row, expected)
        assert np.abs(row[cl.OUTPUT_COLUMNS.index("tau_1")]) <= 20.0


def test_the_loops_kernels_run_without_numbas_runtime_and_allocate_nothing(tmp_path: Path) -> None:
    """The stage, the row and what obs computes are compiled without reference counts; the loop's
    compiled calls allocate nothing in 10 steps or 200 (numba's counters: no clock, any machine)."""
    kernels = [student_stage.stage_into, student_stage.begin_into, student_stage.rates_into, student_row.row_into]
    kernels += [student_stage.returns_finite, obs_buffer.observe_into, obs_buffer.observe_state_into]
    kernels += [obs_buffer.task_model_of, obs_buffer.regressor_of, task_space.task_model_into]
    kernels += [task_space.task_regressor_into, linalg.matmul_into, linalg.matmul_tn_into]
    kernels += [planar.solve_extended_jacobian_transpose_into]
    slow = [k.py_func.__name__ for k in kernels if k.targetoptions.get("_nrt") is not False]
    assert not slow, f"compiled with numba's runtime: {slow}"

    from numba.core.runtime import rtsys

    from app.control import student
    from app.control.observation import ControllerModel
    from app.sim.student_loop import StudentLoop

    _nrt_python = importlib.import_module("numba.core.runtime._nrt_python")
    sim = Simulation(Scenario(controller="none"))
    law = sim.law
    model = ControllerModel.make(law.geo, law.Pi, law.psi_nominal, law.gains)
    solution = ROOT / "lessons" / "exercises" / "solutions" / "07_parameter_estimation.py"
    loop = StudentLoop(student.load(solution), model, law, sim.plant, sim.limits)
    w0 = loop.initial_state(sim.y[:7], sim.scenario)
    was_enabled = _nrt_python.memsys_stats_enabled()
    _nrt_python.memsys_enable_stats()
    try:
        counts = []
        for n in (10, 10, 200):  # the first call may load kernels from the cache
            starts, hs, ends = sim._plan(0, n)
            refs, forces, sensors = sim._inputs(starts, hs)
            before = rtsys.get_allocation_stats()
            steps = loop.steps(w0, starts, hs, refs, forces, sensors, ends % 10 == 0)
            after = rtsys.get_allocation_stats()
            assert steps.status == cl.STATUS_OK and steps.done == n and steps.n_rows == n // 10
            counts.append(after.alloc - before.alloc)
    finally:
        if not was_enabled:
            _nrt_python.memsys_disable_stats()
    assert counts[1:] == [0, 0], f"the loop's compiled calls allocated: {counts}"
