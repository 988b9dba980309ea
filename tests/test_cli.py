"""The headless CLI: a stable interface for scripts and graders."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.cli import lesson_main, main
from app.cli.reference import expand
from app.errors import ConfigError
from app.lesson import Lesson, Verdict, discover_lessons, lessons_dir
from app.sim.recorder import COLUMNS, read_csv
from app.sim.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]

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


# -- a run that stops early (review: it exited 0) ---------------------------------------------------
#: K = 10^6 is far too stiff for RK4 at dt = 1 ms: the state blows up in the first step.
DIVERGING = ["run", "--k", "1e6", "--duration", "2"]


@pytest.mark.parametrize("quiet", [[], ["--quiet"]])
def test_a_run_that_stops_early_exits_1_after_writing_its_outputs(
    quiet: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    csv, summary = tmp_path / "run.csv", tmp_path / "run.json"
    assert main([*DIVERGING, *quiet, "--out", str(csv), "--summary", str(summary)]) == 1
    out, err = capsys.readouterr()
    data = json.loads(summary.read_text())
    assert data["status"] == "diverged" and read_csv(csv).status == "diverged"
    assert err.strip().splitlines() == [f"mm-lab: run stopped early (diverged): {data['message']}"]
    assert ("status: diverged" in out) != bool(quiet)  # the summary is still printed, unless --quiet


def test_a_run_that_stops_early_with_assert_converged_names_the_stop_first(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main([*DIVERGING, "--quiet", "--assert-converged"]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[0].startswith("mm-lab: run stopped early (diverged): diverged at t = ")
    assert lines[1:] and all(line.startswith("not converged: ") for line in lines[1:])
    assert "run completed (status ok)" in lines[1]


def test_the_console_script_exits_1_when_the_run_diverges() -> None:
    out = subprocess.run([sys.executable, "-m", "app", *DIVERGING], capture_output=True, text=True, check=False)
    assert out.returncode == 1, out.stderr
    assert "status: diverged" in out.stdout
    assert len(out.stderr.strip().splitlines()) == 1 and "stopped early (diverged)" in out.stderr


# -- serve --lesson and the lesson launcher -------------------------------------------------------
@pytest.fixture
def served(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """Replace the live app by a recorder of what it would have been started with."""
    import app.ui.server as server

    calls: dict[str, Any] = {}

    def fake_serve(scenario: Scenario, **options: Any) -> None:
        calls.update(options, scenario=scenario)

    monkeypatch.setattr(server, "serve", fake_serve)
    return calls


def _serve_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as info:
        main(["serve", *argv])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "error" in err, err
    return err


def _help(command: str, capsys: pytest.CaptureFixture[str]) -> str:
    """`mm-lab COMMAND --help`, whitespace collapsed (argparse wraps to the terminal's width)."""
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    return " ".join(capsys.readouterr().out.split())


#: A value for every scenario flag of serve (`--urdf` is not one: a lesson runs on the given robot).
SCENARIO_ARGS: dict[str, list[str]] = {
    "--controller": ["none"],
    "--trajectory": ["hold"],
    "--force": ["sine"],
    "--force-x": ["1"],
    "--force-y": ["1"],
    "--force-period": ["5"],
    "--duration": ["5"],
    "--dt": ["0.002"],
    "--log-dt": ["0.02"],
    "--lambda": ["3"],
    "--k": ["50"],
    "--kf": ["0.01"],
    "--ku": ["1"],
    "--payload": ["1"],
    "--param-scale": ["1.1"],
    "--sensor-noise": ["1"],
    "--sensor-bias": ["1", "2"],
    "--torque-limit": ["100"],
    "--seed": ["3"],
    "--psi-hat0": ["0"] * 8,
    "--from": ["run.csv"],
}


def test_scenario_args_cover_every_scenario_flag_of_serve(capsys: pytest.CaptureFixture[str]) -> None:
    text = _help("serve", capsys)
    group = text.split("scenario (defaults: the paper's section 5):")[1].split("controller files run supervised")[0]
    flags = set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", group)) - {"--urdf"}
    assert flags == set(SCENARIO_ARGS)


@pytest.mark.parametrize("flag", SCENARIO_ARGS)
def test_serve_lesson_refuses_each_scenario_flag_by_name(
    flag: str, served: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    err = _serve_error(["--lesson", "3", flag, *SCENARIO_ARGS[flag]], capsys)
    assert set(re.findall(r"--[a-z][a-z0-9-]*", err)) == {"--lesson", flag}, err
    assert not served


def test_serve_lesson_names_only_the_flags_given(served: dict[str, Any], capsys: pytest.CaptureFixture[str]) -> None:
    err = _serve_error(["--controller", "adaptive", "--lesson", "no_compensation", "--kf", "5e-3"], capsys)
    assert "--controller --kf would be ignored" in err
    assert not {"--force", "--k", "--urdf", "--lambda"} & set(err.split())
    assert not served


def test_serve_lesson_takes_the_robot_and_the_classroom_options(
    served: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    from robot_description import URDF_PATH

    argv = ["serve", "--lesson", "3", "--urdf", str(URDF_PATH), "--lab", "--max-sims", "4", "--port", "0"]
    assert main(argv) == 0
    assert served["lesson"] == "no_compensation" and served["mode"] == "lab" and served["max_sims"] == 4
    assert served["robot"] is not None


@pytest.mark.parametrize("name", ["3", "03", "no_compensation", "03_no_compensation", "lessons/03_no_compensation.py"])
def test_serve_lesson_by_number_slug_or_file_name(name: str, served: dict[str, Any]) -> None:
    assert main(["serve", "--lesson", name]) == 0
    assert served["lesson"] == "no_compensation"


@pytest.mark.parametrize("name", ["42", "0", "nope", "04_no_compensation", "3.9", "no_compensation.txt"])
def test_serve_unknown_lesson_lists_the_slugs(
    name: str, served: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    err = _serve_error(["--lesson", name], capsys)
    assert f"unknown lesson {name!r}" in err
    assert all(repr(lesson.slug) in err for lesson in discover_lessons())
    assert not served


# -- serve --replay -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short headless run to replay."""
    path = tmp_path_factory.mktemp("replay") / "run.csv"
    assert main(["run", "--duration", "0.5", "--out", str(path), "--quiet"]) == 0
    return path


def _broken(recording: Path, folder: Path, kind: str) -> Path:
    """A file that is not a complete recording: binary, text without the scenario line, rows cut short."""
    out = folder / f"{kind}.csv"
    text = recording.read_text()
    if kind == "binary":
        out.write_bytes(bytes(range(256)) * 4)
    elif kind == "no_scenario":
        out.write_text("\n".join(ln for ln in text.split("\n") if not ln.startswith("# scenario:")))
    elif kind == "truncated":
        out.write_text(text[: len(text) // 2])  # cut inside a row, as an interrupted download
    else:  # a row with a value missing
        lines = text.split("\n")
        lines[-3] = lines[-3].rsplit(",", 1)[0]
        out.write_text("\n".join(lines))
    return out


@pytest.mark.parametrize(
    ("kind", "says"),
    [
        ("binary", "not a text file"),
        ("no_scenario", "no '# scenario:' line"),
        ("truncated", "cut off"),
        ("short_row", "values, expected"),
    ],
)
def test_serve_replay_of_a_bad_file_exits_2_with_one_line_before_serving(
    kind: str, says: str, recording: Path, tmp_path: Path, served: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    err = _serve_error(["--replay", str(_broken(recording, tmp_path, kind))], capsys)
    assert says in err, err
    assert not served


def test_serve_replay_passes_the_recording_and_its_scenario(recording: Path, served: dict[str, Any]) -> None:
    assert main(["serve", "--replay", str(recording), "--presenter", "--port", "0"]) == 0
    run = served["replay"]
    assert run is not None and run.recording.data.shape[0] == 51 and served["mode"] == "presenter"
    assert served["scenario"] == run.scenario and run.scenario.duration == 0.5


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--kf", "1e-3"], "so --kf would be ignored"),
        (["--from", "x.csv"], "so --from would be ignored"),
        (["--lesson", "3"], "choose one"),
        (["--controller", "my_controller.py"], "ran the built-in 'adaptive'"),
        (["--replay", "/nonexistent/run.csv"], "cannot read /nonexistent/run.csv"),
    ],
)
def test_serve_replay_refuses_what_makes_no_sense_with_it(
    argv: list[str], says: str, recording: Path, served: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    err = _serve_error(["--replay", str(recording), *argv], capsys)
    assert says in err, err
    assert not served


def test_serve_replay_warns_of_a_recording_made_on_another_robot(
    recording: Path, tmp_path: Path, served: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    other = tmp_path / "other_robot.csv"
    lines = recording.read_text().split("\n")
    i = next(k for k, line in enumerate(lines) if line.startswith("# plant: "))
    psi = json.loads(lines[i][len("# plant: ") :])["psi"]
    lines[i] = "# plant: " + json.dumps({"psi": [2.0 * psi[0], *psi[1:]]})  # a heavier platform
    other.write_text("\n".join(lines))
    assert main(["serve", "--replay", str(other), "--port", "0"]) == 0
    err = capsys.readouterr().err
    assert "warning: other_robot.csv was simulated on a robot whose parameters" in err and served["replay"]
    assert main(["serve", "--replay", str(recording), "--port", "0"]) == 0
    assert "warning" not in capsys.readouterr().err


def _lesson() -> Lesson:
    return Lesson(99, "launcher", "A lesson to launch", "(1)", Scenario(), "none", lambda: Verdict(True, {}, "ok"))


@pytest.fixture
def no_server(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail, rather than hang in viser's thread, if the live app is started."""
    import app.ui.server as server

    def refuse(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("the live app was started")

    monkeypatch.setattr(server, "serve", refuse)


@pytest.mark.parametrize(
    "argv", [["--port", "70000"], ["--port", "-1"], ["--port", "http"], ["--host", "256.0.0.1"], ["--bogus"]]
)
def test_the_lesson_launcher_refuses_bad_options_with_one_line(
    argv: list[str], no_server: None, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as info:
        lesson_main(_lesson(), argv)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "error" in err, err


@pytest.mark.parametrize("argv", [["--port", "70000"], ["--host", "256.0.0.1"]])
def test_the_lesson_launcher_checks_like_serve(
    argv: list[str], no_server: None, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit):
        lesson_main(_lesson(), argv)
    launcher = capsys.readouterr().err.split("error: ", 1)[1]
    assert _serve_error(argv, capsys).split("error: ", 1)[1] == launcher.strip()


def test_the_lesson_launcher_reports_a_server_failure_in_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import app.ui.server as server

    def failing(*args: Any, **kwargs: Any) -> None:
        raise ConfigError("cannot serve on 127.0.0.1:8080: no")

    monkeypatch.setattr(server, "serve", failing)
    with pytest.raises(SystemExit) as info:
        lesson_main(_lesson(), [])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot serve on 127.0.0.1:8080" in err


def test_a_lesson_file_with_a_bad_port_exits_2_at_once() -> None:
    path = lessons_dir() / "05_force_estimation.py"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, str(path), "--port", "70000"], capture_output=True, text=True, env=env, timeout=60
    )
    assert out.returncode == 2
    assert out.stderr.strip() == "05_force_estimation.py: error: --port must be 0-65535 (0: any free port), got 70000"


# -- help and docs -------------------------------------------------------------------------------
def test_help_says_what_reads_the_sensor_and_how_to_name_a_lesson(capsys: pytest.CaptureFixture[str]) -> None:
    text = _help("run", capsys)
    options = text.split("scenario (defaults")[1]
    for flag in ("--sensor-noise N", "--sensor-bias FX FY"):
        assert "only the measured controller reads the sensor" in options.split(flag)[1].split(" --")[0]
    lesson_help = _help("serve", capsys).split("--lesson LESSON")[-1].split(" --")[0]
    assert "number" in lesson_help and "03_no_compensation" in lesson_help


def _readme_synopsis() -> str:
    """The synopsis the docs' Headless runs page shows (generated from the parser at build time)."""
    return expand((ROOT / "docs" / "run.md").read_text()).split("```text\n")[1].split("```")[0]


def test_docs_synopsis_lists_every_run_flag_and_choice(capsys: pytest.CaptureFixture[str]) -> None:
    text = _help("run", capsys)
    usage = text.split("options:")[0]
    flags = set(re.findall(r"\[(--[a-z][a-z0-9-]*)", usage)) - {"--help"}
    synopsis = _readme_synopsis()
    assert flags == set(re.findall(r"\[(--[a-z][a-z0-9-]*)", synopsis))
    for flag, choices in re.findall(r"\[(--[a-z-]+) \{([a-z,_]+)\}\]", usage):
        assert f"[{flag} {{{choices}}}]" in synopsis


def test_docs_document_the_exit_codes() -> None:
    section = (ROOT / "docs" / "run.md").read_text()
    assert "- **0**: the run completed" in section
    assert "- **1**: the run stopped early" in section and "--assert-converged` failed" in section
    assert "- **2**: bad arguments" in section
