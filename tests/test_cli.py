"""The headless CLI: a stable interface for scripts and graders."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.sim.recorder import COLUMNS, read_csv

REQUIRED_HEADER = (
    "t,x_c,y_c,phi,theta_r,theta_l,theta_1,theta_2,x_ee,y_ee,x_p,y_p,x_ee_d,y_ee_d,x_p_d,y_p_d,f_x,f_y,"
    "f_x_hat,f_y_hat,m_c_hat,m_w_hat,m_1_hat,m_2_hat,I_c_hat,I_w_hat,I_1_hat,I_2_hat,tau_r,tau_l,tau_1,tau_2,V"
)


@pytest.mark.parametrize(
    "argv",
    [
        ["--controller", "bogus"],
        ["--force", "triangle"],
        ["--trajectory", "spiral"],
        ["--dt", "0"],
        ["--dt", "-0.001"],
        ["--duration", "0"],
        ["--duration", "-5"],
        ["--k", "-1"],
        ["--lambda", "0"],
        ["--kf", "-5e-3"],
        ["--ku", "1", "2"],
        ["--force-period", "0"],
        ["--payload", "-1"],
        ["--dt", "abc"],
        ["--log-dt", "0.0001"],
        ["--unknown-flag"],
        ["--urdf", "/nonexistent/robot.urdf"],
        ["--psi-hat0", "1", "2"],
    ],
)
def test_bad_arguments_exit_2_with_one_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["run", *argv])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "error" in err


def test_csv_schema_summary_and_reproduction(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv, summary = tmp_path / "run.csv", tmp_path / "run.json"
    argv = ["run", "--controller", "estimated", "--duration", "2", "--force-x", "30", "--k", "80", "--quiet"]
    assert main([*argv, "--out", str(csv), "--summary", str(summary)]) == 0
    lines = csv.read_text().splitlines()
    header = next(line for line in lines if not line.startswith("#"))
    assert header.startswith(REQUIRED_HEADER)
    rec = read_csv(csv)
    t = rec.column("t")
    assert t[0] == 0.0 and np.allclose(np.diff(t), 0.01) and np.isclose(t[-1], 2.0)
    assert rec.scenario["force_x"] == 30.0 and rec.scenario["K"] == [80.0]
    assert np.allclose(rec.column("f_x"), 30.0)
    data = json.loads(summary.read_text())
    assert data["status"] == "ok" and data["scenario"]["controller"] == "estimated"
    assert np.isclose(data["final_e_ee"], np.hypot(rec.column("e_x_ee")[-1], rec.column("e_y_ee")[-1]), rtol=1e-6)
    # --from reproduces the run exactly from its CSV
    again = tmp_path / "again.csv"
    assert main(["run", "--from", str(csv), "--out", str(again), "--quiet"]) == 0
    assert np.array_equal(read_csv(again).data, rec.data)
    assert len(COLUMNS) == rec.data.shape[1]


def test_assert_converged_passes_and_fails(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--controller", "measured", "--duration", "10", "--assert-converged", "--quiet"]) == 0
    code = main(["run", "--controller", "estimated", "--duration", "3", "--assert-converged", "--quiet"])
    assert code == 1  # 3 s is too short for F_hat to reach F within 1 N
    assert "not converged" in capsys.readouterr().err


def test_console_script_runs() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "app", "run", "--duration", "1", "--controller", "none"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "status: ok" in out.stdout


def test_unreadable_urdf_is_one_line_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/></robot>")
    with pytest.raises(SystemExit) as info:
        main(["run", "--urdf", str(bad)])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "missing joints" in err and len(err.strip().splitlines()) == 1
