"""Exercises and grading: full marks for the solutions, the right points lost for the usual mistakes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.cli import main
from app.grading import Exercise, Result, discover_exercises, grade, gradescope

ROOT = Path(__file__).resolve().parents[1]
SOLUTIONS = ROOT / "lessons" / "exercises" / "solutions"
EXERCISES = {ex.lesson: ex for ex in discover_exercises()}


def variant(tmp_path: Path, lesson: int, old: str, new: str) -> Path:
    """The lesson's solution with one line changed (the mistake under test)."""
    source = (SOLUTIONS / EXERCISES[lesson].template.name).read_text()
    assert source.count(old) == 1, old
    path = tmp_path / f"variant_{lesson}.py"
    path.write_text(source.replace(old, new))
    return path


def scores(results: list[Result]) -> dict[str, float]:
    return {r.name: r.score for r in results}


def lost(ex: Exercise, results: list[Result]) -> set[str]:
    return {r.name for r in results if r.score < r.max_score}


def test_lessons_3_5_7_have_exercises_with_templates() -> None:
    assert {3, 5, 7} <= set(EXERCISES)
    for ex in EXERCISES.values():
        assert ex.template.is_file() and (SOLUTIONS / ex.template.name).is_file()
        assert "YOUR PART" in ex.template.read_text() and ex.max_points == 10


@pytest.mark.parametrize("lesson", [3, 5, 7])
def test_the_solutions_get_full_marks_and_the_templates_do_not(lesson: int) -> None:
    ex = EXERCISES[lesson]
    results = grade(ex, SOLUTIONS / ex.template.name)
    assert all(r.score == r.max_score for r in results), [r.output for r in results]
    template = grade(ex, ex.template)
    assert sum(r.score for r in template) < ex.max_points / 2


def test_a_flipped_estimator_sign_loses_the_force_points_with_the_reason(tmp_path: Path) -> None:
    ex = EXERCISES[5]
    path = variant(tmp_path, 5, "F_hat_dot = -(obs.E_x.T @ s) / obs.Kf", "F_hat_dot = (obs.E_x.T @ s) / obs.Kf")
    results = grade(ex, path)
    assert lost(ex, results) == {c.name for c in ex.criteria[1:]}  # it still runs: 1 point of 10
    force = next(r for r in results if r.name.startswith("F̂ within"))
    assert "opposite sign" in force.output


def test_a_missing_term_loses_the_agreement_points(tmp_path: Path) -> None:
    ex = EXERCISES[3]
    path = variant(tmp_path, 3, "obs.M_x @ X_ddot_r + obs.C_x @ X_dot_r", "obs.M_x @ X_ddot_r")
    results = grade(ex, path)
    assert lost(ex, results) == {"agrees with the built-in law `none` (τ within 1e-6 N m)"}
    assert "missing or mistyped term" in results[-1].output and "tau_" in results[-1].output


def test_theorem_3_without_the_force_term_loses_tracking_and_agreement(tmp_path: Path) -> None:
    ex = EXERCISES[7]
    path = variant(tmp_path, 7, "tau_x = Y @ psi_hat + obs.K * s - obs.E_x @ F_hat", "tau_x = Y @ psi_hat + obs.K * s")
    results = grade(ex, path)
    names = lost(ex, results)
    assert ex.criteria[0].name not in names
    assert {ex.criteria[2].name, ex.criteria[4].name} <= names


def test_a_raising_controller_scores_zero_and_says_where(tmp_path: Path) -> None:
    ex = EXERCISES[5]
    path = variant(tmp_path, 5, "    F_hat = obs.state\n", "    F_hat = obs.state\n    raise ValueError('not yet')\n")
    results = grade(ex, path)
    assert sum(r.score for r in results) == 0
    assert f"{path}:12: control(obs) raised ValueError: not yet" in results[0].output


def test_a_file_that_does_not_load_scores_zero_and_results_are_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = tmp_path / "broken.py"
    broken.write_text("def control(obs)\n")
    out = tmp_path / "results.json"
    assert main(["grade", str(broken), "--lesson", "5", "--results", str(out)]) == 1
    data = json.loads(out.read_text())
    assert data["score"] == 0 and len(data["tests"]) == 4
    assert all(":1: syntax error" in t["output"] for t in data["tests"])
    assert "score: 0/10" in capsys.readouterr().out


def test_cli_exercise_init_then_grade_writes_gradescope_results(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mine = tmp_path / "mine.py"
    assert main(["exercise", "05_force_estimation", "--init", str(mine)]) == 0
    assert mine.read_text() == EXERCISES[5].template.read_text()
    with pytest.raises(SystemExit) as info:
        main(["exercise", "5", "--init", str(mine)])  # never overwrites without --force
    assert info.value.code == 2
    mine.write_text((SOLUTIONS / "05_force_estimation.py").read_text())
    out = tmp_path / "results.json"
    assert main(["grade", str(mine), "--lesson", "force_estimation", "--results", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data == gradescope(grade(EXERCISES[5], mine))
    assert data["score"] == 10 and {"name", "score", "max_score", "output"} == set(data["tests"][0])
    assert "(full marks)" in capsys.readouterr().out
