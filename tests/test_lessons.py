"""Every lesson's claim holds headless, and every lesson file is a well-formed, runnable script."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from app.cli import lesson_main
from app.lesson import Lesson, Verdict, discover_lessons, lessons_dir, report
from app.sim.challenge import ChallengeScore, challenge_score
from app.sim.recorder import COLUMN_INDEX, COLUMNS, Recording
from app.sim.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
LESSONS = discover_lessons()
FILES = sorted(lessons_dir().glob("[0-9][0-9]_*.py"))
#: Lessons whose claim takes long runs (lesson 7: two 60 s runs): marked slow, still run by the README's command.
SLOW_LESSONS = {"parameter_estimation"}
#: The paper numbers its equations (1)-(52).
EQUATION = re.compile(r"\((\d{1,2})\)")


def _file_of(lesson: Lesson) -> Path:
    return next(p for p in FILES if p.stem == f"{lesson.number:02d}_{lesson.slug}")


def test_there_are_nine_lessons_numbered_in_order() -> None:
    assert len(LESSONS) >= 9
    assert [lesson.number for lesson in LESSONS] == list(range(1, len(LESSONS) + 1))
    assert len({lesson.slug for lesson in LESSONS}) == len(LESSONS)
    assert len(FILES) == len(LESSONS)


@pytest.mark.parametrize("lesson", LESSONS, ids=lambda lesson: lesson.slug)
def test_lesson_file_is_well_formed(lesson: Lesson) -> None:
    """Title in the first docstring line (viser's examples), text citing the paper, the main guard."""
    path = _file_of(lesson)
    source = path.read_text()
    doc = ast.get_docstring(ast.parse(source))
    assert doc is not None and doc.splitlines()[0] == lesson.title
    numbers = {int(n) for n in EQUATION.findall(lesson.text)}
    assert numbers & set(range(1, 53)), f"{path.name}: the text cites no equation number of the paper"
    assert "Try in the app" in lesson.text and "Questions" in lesson.text
    assert isinstance(lesson.scenario, Scenario) and lesson.claim
    assert source.rstrip().endswith('if __name__ == "__main__":\n    raise SystemExit(lesson_main(LESSON))')


@pytest.mark.parametrize(
    "lesson",
    [pytest.param(lesson, marks=[pytest.mark.slow] if lesson.slug in SLOW_LESSONS else []) for lesson in LESSONS],
    ids=lambda lesson: lesson.slug,
)
def test_lesson_claim_holds(lesson: Lesson) -> None:
    verdict = lesson.check()
    print(report(lesson, verdict))
    assert verdict.measured and all(np.isfinite(v) for v in verdict.measured.values())
    assert verdict.passed, report(lesson, verdict)


def test_a_lesson_runs_as_a_script_headless() -> None:
    path = _file_of(LESSONS[2])
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, str(path), "--headless"], capture_output=True, text=True, env=env, timeout=300, check=False
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.startswith(f"Lesson {LESSONS[2].number}: {LESSONS[2].title}")
    assert "\nPASS: " in out.stdout


def test_a_failed_claim_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    lesson = Lesson(
        99, "fails", "A claim that fails", "(1)", Scenario(), "never", lambda: Verdict(False, {"x": 1.0}, "no")
    )
    assert lesson_main(lesson, ["--headless"]) == 1
    assert "FAIL: no" in capsys.readouterr().out


# -- the challenge score (lesson 9, shared with the live app) ------------------------------------
def _rows(t: np.ndarray, F: np.ndarray, e: np.ndarray) -> np.ndarray:
    rows = np.zeros((t.size, len(COLUMNS)))
    rows[:, COLUMN_INDEX["t"]] = t
    rows[:, COLUMN_INDEX["f_x"]], rows[:, COLUMN_INDEX["f_y"]] = F[:, 0], F[:, 1]
    rows[:, COLUMN_INDEX["e_x_ee"]], rows[:, COLUMN_INDEX["e_y_ee"]] = e[:, 0], e[:, 1]
    return rows


def test_challenge_score_counts_time_inside_the_bound_while_pushed() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    pushed = (t >= 2.0) & (t < 6.0)  # 4 s of push
    F = np.where(pushed[:, None], [30.0, -40.0], 0.0)
    e = np.where((t >= 5.0)[:, None], [0.03, 0.04], [0.001, 0.0])  # 5 cm from t = 5 s
    score = challenge_score(_rows(t, F, e), bound=0.02)
    assert isinstance(score, ChallengeScore)
    assert score.pushed_time == pytest.approx(4.0)
    assert score.inside_time == pytest.approx(3.0)
    assert score.score == pytest.approx(75.0)
    assert score.max_error == pytest.approx(0.05)
    assert score.max_force == pytest.approx(50.0)
    assert "75/100" in score.describe()
    recording = Recording(_rows(t, F, e), Scenario().to_dict(), "ok", "")
    assert challenge_score(recording, bound=0.02) == score


def test_challenge_score_before_any_push_is_zero() -> None:
    t = np.arange(0.0, 1.0, 0.01)
    score = challenge_score(_rows(t, np.zeros((t.size, 2)), np.zeros((t.size, 2))))
    assert score.pushed_time == 0.0 and score.score == 0.0 and "push" in score.describe()
    assert challenge_score(np.empty((0, len(COLUMNS)))).score == 0.0
    with pytest.raises(ValueError):
        challenge_score(np.zeros((3, 4)))
    with pytest.raises(ValueError):
        challenge_score(_rows(t, np.zeros((t.size, 2)), np.zeros((t.size, 2))), bound=0.0)
