"""A student's controller file: the contract, obs, the Python RK4 path, errors, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.control import student
from app.control.observation import ControllerModel, Observation
from app.errors import ConfigError
from app.model import task_space
from app.model.dynamics import controller_model
from app.model.parameters import psi_from_model, psi_to_beta
from app.model.robot import load_robot
from app.sim import controller_files
from app.sim.claims import convergence
from app.sim.recorder import COLUMNS, read_csv
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
SOLUTIONS = ROOT / "lessons" / "exercises" / "solutions"
THEOREM_2 = SOLUTIONS / "05_force_estimation.py"


def write(tmp_path: Path, source: str, name: str = "ctrl.py") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(source))
    return path


def run_file(path: Path, **fields: object) -> Simulation:
    controller_files.trust(path)
    return Simulation(Scenario(controller=str(path), **fields))  # type: ignore[arg-type]


def test_task_space_kernels_match_pinocchio() -> None:
    """M_x, C_x (22) and Y with Y psi = M_x X_ddot_r + C_x X_dot_r + G_x, against pinocchio, any psi."""
    robot = load_robot()
    g = robot.geometry
    Pi = psi_to_beta(g.L_c1, g.L_c2)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.normal(size=7)
        q[6] = rng.uniform(0.3, 2.8)
        eta_dot, a, b = rng.normal(size=4), rng.normal(size=4), rng.normal(size=4)
        psi = psi_from_model(robot.model) * rng.uniform(0.5, 2.0, size=8)
        ref = controller_model(robot, psi)
        _X, _X_dot, J_e, J_e_dot, P, P_dot, u, rates = task_space.task_kinematics(q, eta_dot, g.as_array())
        M_x, C_x = task_space.task_inertia_coriolis(P, P_dot, u, rates, g.as_array(), Pi @ psi)
        tsd = ref.task_space_dynamics(q, eta_dot)
        assert np.allclose(M_x, tsd.M_x, rtol=1e-10, atol=1e-10)
        assert np.allclose(C_x, tsd.C_x, rtol=1e-10, atol=1e-10)
        assert np.allclose(J_e, ref.extended_jacobian(q), atol=1e-12)
        assert np.allclose(J_e_dot, ref.extended_jacobian_dot(q, eta_dot), atol=1e-12)
        Y = task_space.task_regressor(P, P_dot, u, rates, g.as_array(), Pi, a, b)
        assert np.allclose(Y @ psi, M_x @ b + C_x @ a + tsd.G_x, rtol=1e-10, atol=1e-10)


def test_obs_has_the_contract_and_computes_the_model_lazily() -> None:
    robot = load_robot()
    g = robot.geometry
    psi = psi_from_model(robot.model)
    gains = (np.full(4, 2.0), np.full(4, 100.0), np.full(2, 5e-3), np.full(8, 2.0))
    model = ControllerModel.make(g.as_array(), psi_to_beta(g.L_c1, g.L_c2), psi, gains)
    y = np.array([0.0, 0.0, np.pi / 2, 0.0, 0.0, np.pi / 4, -np.pi / 4, 0.1, 0.2, 0.3, 0.4])
    ref = np.arange(12.0).reshape(3, 4)
    obs = Observation(0.5, y, ref, np.array([1.0, 2.0]), np.zeros(3), model)
    shapes = {"q": (7,), "eta_dot": (4,), "X": (4,), "X_dot": (4,), "J_e": (4, 4), "J_e_dot": (4, 4)}
    shapes |= {"F_sensor": (2,), "state": (3,), "lam": (4,), "K": (4,), "Kf": (2,), "Ku": (8,), "E_x": (4, 2)}
    shapes |= {"Xd": (4,), "Xd_dot": (4,), "Xd_ddot": (4,), "psi_nominal": (8,)}
    for attr, shape in shapes.items():
        assert np.shape(getattr(obs, attr)) == shape, attr
    assert np.allclose(obs.X_dot, obs.J_e @ obs.eta_dot)
    assert obs.M_x_ is None  # nothing computed until the controller reads it
    assert obs.M_x.shape == (4, 4) and obs.C_x_ is not None and np.all(obs.G_x == 0)
    Y = obs.regressor(np.ones(4), np.ones(4))
    assert np.allclose(Y @ psi, obs.M_x @ np.ones(4) + obs.C_x @ np.ones(4))
    with pytest.raises(ValueError):
        obs.K[0] = 1.0  # shared arrays are read-only


@pytest.mark.parametrize(
    ("solution", "builtin", "force"),
    [
        ("03_no_compensation.py", "none", "constant"),
        ("05_force_estimation.py", "estimated", "square"),
        ("07_parameter_estimation.py", "adaptive", "constant"),
    ],
)
def test_solutions_reproduce_the_builtin_laws_to_round_off(solution: str, builtin: str, force: str) -> None:
    """Same step plan (the square force's edges split steps), same states, same CSV rows."""
    fields = {"duration": 2.0, "force": force, "force_period": 1.0}
    rec = run_file(SOLUTIONS / solution, **fields).run()
    ref = Simulation(Scenario(controller=builtin, **fields)).run()  # type: ignore[arg-type]
    assert rec.status == ref.status == "ok"
    assert rec.data.shape == ref.data.shape
    assert np.abs(rec.data - ref.data).max() < 1e-9
    assert np.abs(rec.column("tau_1")).max() > 1.0  # a real comparison, not two zero columns


def test_a_returned_object_works_and_the_claim_follows_what_it_returns(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        """
        import types
        import numpy as np
        name = "object return"
        n_states = 2
        def control(obs):
            e, e_dot = obs.Xd - obs.X, obs.Xd_dot - obs.X_dot
            X_dot_r, X_ddot_r = obs.Xd_dot + obs.lam * e, obs.Xd_ddot + obs.lam * e_dot
            s = X_dot_r - obs.X_dot
            tau_x = obs.M_x @ X_ddot_r + obs.C_x @ X_dot_r + obs.K * s - obs.E_x @ obs.state
            return types.SimpleNamespace(tau=obs.J_e.T @ tau_x, state_dot=-s[:2] / obs.Kf, F_hat=obs.state)
        """,
    )
    rec = run_file(path, duration=6.0).run()
    assert rec.status == "ok" and rec.spec is not None and rec.spec.title == "object return"
    names = [c.name for c in convergence(rec)]
    assert any("F - F_hat" in n for n in names) and all(c.passed for c in convergence(rec)), names
    assert abs(rec.column("f_x_hat")[-1] - 50.0) < 0.1


def test_gain_changes_reach_obs(tmp_path: Path) -> None:
    seen = tmp_path / "seen.txt"
    path = write(
        tmp_path,
        f"SEEN = []\ndef control(obs):\n    SEEN.append(obs.K[0])\n"
        f"    open({str(seen)!r}, 'w').write(repr(SEEN))\n    return {{'tau': [0, 0, 0, 0]}}\n",
    )
    sim = run_file(path, duration=1.0, force="none")
    sim.advance(2)
    sim.update(sim.scenario.replace(K=(37.0,)))
    sim.advance(2)
    values = eval(seen.read_text())  # the file's own list: its globals live on across a live change
    assert values[0] == 100.0 and values[-1] == 37.0 and len(values) > 8


def _failing(tmp_path: Path, body: str) -> Path:
    """The Theorem 2 solution, failing from t = 0.3 s with `body`."""
    return write(
        tmp_path,
        THEOREM_2.read_text()
        + textwrap.dedent(
            f"""
            _good = control


            def control(obs):
                if obs.t > 0.3:
                    {body}
                return _good(obs)
            """
        ),
    )


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        ("raise RuntimeError('boom')", "control(obs) raised RuntimeError: boom"),
        ("return {'tau': [1.0, 2.0], 'state_dot': [0.0, 0.0]}", "tau of shape (2,), expected (4,)"),
        ("return {'tau': [float('nan')] * 4, 'state_dot': [0.0, 0.0]}", "a non-finite tau"),
        ("return {'tau': [0.0] * 4}", "no 'state_dot'"),
    ],
)
def test_a_failing_controller_stops_the_run_with_file_and_line(tmp_path: Path, body: str, expected: str) -> None:
    path = _failing(tmp_path, body)
    rec = run_file(path, duration=2.0).run()
    assert rec.status == "controller_error"
    assert expected in rec.message and str(path) in rec.message
    assert "Traceback" not in rec.message and "\n" not in rec.message
    t = rec.column("t")
    assert 0.29 < t[-1] < 0.32 and len(t) > 25  # the rows up to the failure are kept
    assert np.isfinite(rec.column("tau_1")[:-1]).all()


def test_the_line_of_a_raise_is_named(tmp_path: Path) -> None:
    path = write(tmp_path, "def helper():\n    return 1 / 0\n\ndef control(obs):\n    return {'tau': helper()}\n")
    rec = run_file(path, duration=0.1).run()
    assert rec.status == "controller_error" and f"{path}:2: control(obs) raised ZeroDivisionError" in rec.message


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("def control(obs)\n    return {}\n", ":1: syntax error"),
        ("def controller(obs):\n    return {}\n", "defines no function control(obs)"),
        ("x = 1\nn_states = 2.5\ndef control(obs):\n    return {}\n", ":2: n_states must be a whole number"),
        ("import no_such_module_here\ndef control(obs):\n    return {}\n", ":1: loading the file raised"),
        ("def control():\n    return {}\n", ":1: control must take one argument"),
    ],
)
def test_a_file_that_cannot_be_loaded_names_file_and_line(tmp_path: Path, source: str, expected: str) -> None:
    path = write(tmp_path, source)
    with pytest.raises(student.ControllerFileError) as info:
        student.load(path)
    assert str(info.value).startswith(str(path)) and expected in str(info.value)


def test_reload_reports_errors_and_keeps_nothing_broken_running(tmp_path: Path) -> None:
    path = write(tmp_path, "name = 'v1'\ndef control(obs):\n    return {'tau': [0, 0, 0, 0]}\n")
    file = controller_files.ControllerFile(path)
    assert file.current is not None and file.current.name == "v1" and not file.changed()
    path.write_text("def control(obs)\n")
    import os

    os.utime(path, (1, 1))  # a save within the same mtime tick still counts
    assert file.changed()
    assert file.reload() is not None and file.current is None and ":1: syntax error" in str(file.error)
    path.write_text("name = 'v2'\ndef control(obs):\n    return {'tau': [0, 0, 0, 0]}\n")
    assert file.reload() is None and file.loaded().name == "v2"


def test_untrusted_paths_are_never_executed(tmp_path: Path) -> None:
    path = write(tmp_path, "raise SystemExit('executed!')\n", "evil.py")
    with pytest.raises(ConfigError, match="named on the command line"):
        Simulation(Scenario(controller=str(path), duration=0.1))


def test_cli_runs_a_file_writes_outputs_and_exits_1_on_a_controller_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _failing(tmp_path, "raise KeyError('gain')")
    out, summary = tmp_path / "run.csv", tmp_path / "run.json"
    code = main(
        ["run", "--controller", str(path), "--duration", "1", "--quiet", "--out", str(out), "--summary", str(summary)]
    )
    err = capsys.readouterr().err.strip()
    assert code == 1 and len(err.splitlines()) == 1 and "controller_error" in err and f"{path}:" in err
    rec = read_csv(out)
    assert rec.status == "controller_error" and 0.29 < rec.column("t")[-1] < 0.32
    assert json.loads(summary.read_text())["status"] == "controller_error"
    assert '# controller: "my force estimator (Theorem 2)" from ' in out.read_text()


def test_cli_load_error_exits_2_before_running(tmp_path: Path) -> None:
    path = write(tmp_path, "n_states = 'two'\ndef control(obs):\n    return {}\n")
    proc = subprocess.run(
        [sys.executable, "-m", "app", "run", "--controller", str(path), "--out", str(tmp_path / "x.csv")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
    )
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert f"{path}:1: n_states" in proc.stderr and not (tmp_path / "x.csv").exists()


def test_cli_assert_converged_and_from_needs_the_file_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "t2.csv"
    argv = ["run", "--controller", str(THEOREM_2), "--duration", "6", "--tol-window", "1", "--out", str(out)]
    assert main([*argv, "--assert-converged", "--quiet"]) == 0
    header = next(line for line in out.read_text().splitlines() if not line.startswith("#"))
    assert tuple(header.split(",")) == COLUMNS
    with pytest.raises(SystemExit) as info:
        main(["run", "--from", str(out), "--duration", "0.1", "--quiet"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and f"add --controller {THEOREM_2}" in err
    assert main(["run", "--from", str(out), "--controller", str(THEOREM_2), "--duration", "0.1", "--quiet"]) == 0


def test_docs_show_the_tested_theorem_2_file_verbatim() -> None:
    section = (ROOT / "docs" / "controller.md").read_text()
    blocks = section.split("```python\n")[1:]
    assert any(block.split("```")[0] == THEOREM_2.read_text() for block in blocks)


def test_f_sensor_is_the_measured_controllers_reading_noise_and_bias_included(tmp_path: Path) -> None:
    """Theorem 1 written against obs.F_sensor reproduces `measured`, stage by stage, noise and all."""
    path = write(
        tmp_path,
        """
        def control(obs):
            e, e_dot = obs.Xd - obs.X, obs.Xd_dot - obs.X_dot
            X_dot_r, X_ddot_r = obs.Xd_dot + obs.lam * e, obs.Xd_ddot + obs.lam * e_dot
            s = X_dot_r - obs.X_dot
            tau_x = obs.M_x @ X_ddot_r + obs.C_x @ X_dot_r + obs.G_x + obs.K * s - obs.E_x @ obs.F_sensor
            return {"tau": obs.J_e.T @ tau_x, "F_hat": obs.F_sensor}
        """,
    )
    fields = {"duration": 1.0, "sensor_noise": 2.0, "sensor_bias": (3.0, -1.0), "seed": 7}
    rec = run_file(path, **fields).run()
    ref = Simulation(Scenario(controller="measured", **fields)).run()  # type: ignore[arg-type]
    cols = [c for c in COLUMNS if c not in ("f_x_est", "f_y_est", "V")]  # `measured` has no estimator state
    assert np.abs(rec.columns(*cols) - ref.columns(*cols)).max() < 1e-9
    assert np.std(rec.column("f_x_hat")) > 1.0  # the noise is there
