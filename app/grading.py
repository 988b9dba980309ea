"""Exercises and their grading: a student's controller file run against measured criteria.

An `Exercise` (one per lesson that has one, in `lessons/exercises/NN_slug.py`) holds the template
the student fills in and `Graded` criteria, each worth points and measured from short runs of the
student's file (and of the built-in law it should reproduce). `grade` runs them; `table` prints
them; `gradescope` gives Gradescope's results JSON (`{"score", "tests": [{"name", "score",
"max_score", "output"}]}`) so a course can drop `mm-lab grade` into its autograder. A teacher's
criteria file (`load_criteria`: `CRITERIA = (Graded(...), ...)`) adds hidden tests, each with its
Gradescope `visibility`; the results JSON never shows what a hidden test runs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from app.control.student import ControllerFileError
from app.errors import MMLabError
from app.lesson import lessons_dir, load_defined
from app.sim.controller_files import ControllerFile, trust
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.sim.supervisor import Supervision, current

#: Gradescope's test visibilities: shown at once, never, after the due date, once grades are published.
VISIBILITIES = ("visible", "hidden", "after_due_date", "after_published")

#: What a criterion measures: (passed, one paragraph saying what was measured and, if failed, why).
Measure = Callable[["Runs"], tuple[bool, str]]


@dataclass(frozen=True)
class Graded:
    """One graded criterion: all of its points or none."""

    name: str
    points: float
    measure: Measure
    visibility: str = "visible"  #: Gradescope's (VISIBILITIES); not "visible": a hidden test

    def __post_init__(self) -> None:
        if self.visibility not in VISIBILITIES:
            raise ValueError(f"criterion {self.name!r}: visibility must be one of {', '.join(VISIBILITIES)}")


@dataclass(frozen=True)
class Exercise:
    """A lesson's exercise: the template, what to implement, and the graded criteria."""

    lesson: int
    slug: str
    title: str
    task: str  #: what the student implements (plain text, Unicode math)
    template: Path
    criteria: tuple[Graded, ...]

    @property
    def max_points(self) -> float:
        """Full marks."""
        return sum(c.points for c in self.criteria)


@dataclass(frozen=True)
class Result:
    """A criterion's outcome for one file."""

    name: str
    score: float
    max_score: float
    output: str
    visibility: str = "visible"  #: the criterion's (Graded.visibility)


class Runs:
    """The student's file and built-in laws on the exercise's scenarios; each run once per grading."""

    def __init__(self, file: ControllerFile, supervision: Supervision | None = None) -> None:
        self.file = file
        self.supervision = supervision
        self._cache: dict[tuple[str, str], Recording] = {}

    def student(self, scenario: Scenario) -> Recording:
        """The student's file on this scenario."""
        return self._run(scenario.replace(controller=str(self.file.path)))

    def builtin(self, scenario: Scenario, controller: str) -> Recording:
        """A built-in controller on this scenario."""
        return self._run(scenario.replace(controller=controller))

    def _run(self, scenario: Scenario) -> Recording:
        key = (scenario.controller, scenario.to_json())
        if key not in self._cache:
            controller = self.file if scenario.controller == str(self.file.path) else None
            sim = Simulation(scenario, controller=controller, supervision=self.supervision)
            try:
                self._cache[key] = sim.run()
            finally:
                sim.close()  # its worker: a grade runs a dozen of them
        return self._cache[key]


#: A whole grade's time limit [s] unless told otherwise: a correct file takes 2-10 s here.
GRADE_SECONDS = 300.0


def grade(exercise: Exercise, path: str | Path, supervision: Supervision | None = None) -> list[Result]:
    """Every criterion of the exercise measured on the file, under `supervision`'s limits.

    Whatever the file does, every criterion gets a Result: a file that does not load scores 0 on
    all, a criterion whose runs the file stopped (stuck, out of memory, out of the grade's time)
    scores 0 with the reason.
    """
    limits = supervision or current().until(GRADE_SECONDS, f"the grade's time limit of {GRADE_SECONDS:g} s")
    file = trust(path)
    try:
        file.loaded()
    except ControllerFileError as exc:
        return [
            Result(c.name, 0.0, float(c.points), f"the file does not load: {exc}", c.visibility)
            for c in exercise.criteria
        ]
    runs = Runs(file, limits)
    results = []
    for c in exercise.criteria:
        try:
            passed, output = c.measure(runs)
        except Exception as exc:  # a criterion that cannot be measured on this file scores 0, with why
            passed, output = False, f"could not be measured: {type(exc).__name__}: {exc}"
        results.append(Result(c.name, float(c.points) if passed else 0.0, float(c.points), output, c.visibility))
    return results


def table(results: Sequence[Result]) -> str:
    """The printed report: points, criterion, what was measured; the total last."""
    lines = [f"{'points':>7}  criterion"]
    for r in results:
        lines.append(f"{r.score:>3g}/{r.max_score:<3g}  {r.name}")
        lines.append(f"{'':9}{r.output}")
    total, full = sum(r.score for r in results), sum(r.max_score for r in results)
    lines.append(f"score: {total:g}/{full:g}" + ("  (full marks)" if total == full else ""))
    return "\n".join(lines)


def gradescope(results: Sequence[Result]) -> dict[str, Any]:
    """Gradescope's autograder results format; a hidden test's output says only whether it passed."""
    return {"score": sum(r.score for r in results), "tests": [_test(r) for r in results]}


def _test(r: Result) -> dict[str, Any]:
    if r.visibility == "visible":
        return {"name": r.name, "score": r.score, "max_score": r.max_score, "output": r.output}
    verdict = "passed" if r.score == r.max_score else "not passed"
    output = f"{verdict} (a hidden test: what it runs is not shown)"
    return {"name": r.name, "score": r.score, "max_score": r.max_score, "output": output, "visibility": r.visibility}


def with_criteria(exercise: Exercise, extra: Sequence[Graded]) -> Exercise:
    """The exercise with a teacher's criteria added after its own."""
    return replace(exercise, criteria=(*exercise.criteria, *extra))


def load_criteria(path: Path) -> tuple[Graded, ...]:
    """The CRITERIA a teacher's criteria file defines (`CRITERIA = (Graded(...), ...)`, as in lessons/exercises)."""
    found = load_defined(path, f"mm_lab_criteria_{path.stem}", "CRITERIA", tuple)
    if not found or not all(isinstance(c, Graded) for c in found):
        raise ImportError(f"{path}: CRITERIA must be a non-empty tuple of Graded(...) criteria")
    return found


def exercises_dir() -> Path:
    """The folder holding the exercise definitions."""
    return lessons_dir() / "exercises"


def load_exercise_file(path: Path) -> Exercise:
    """The EXERCISE defined by one exercise file."""
    return load_defined(path, f"lessons.exercises._{path.stem}", "EXERCISE", Exercise)


def find_exercise(name: str) -> Exercise:
    """The exercise of the lesson `name` names (number, slug or NN_slug); MMLabError if none."""
    exercises = discover_exercises()
    key = Path(name).name.removesuffix(".py")
    for ex in exercises:
        if (key.isdigit() and int(key) == ex.lesson) or key in (ex.slug, f"{ex.lesson:02d}_{ex.slug}"):
            return ex
    choices = ", ".join(f"{ex.lesson} ({ex.slug})" for ex in exercises)
    raise MMLabError(f"no exercise for lesson {name!r}; lessons with an exercise: {choices}")


def discover_exercises() -> list[Exercise]:
    """Every exercise, by lesson number."""
    files = sorted(exercises_dir().glob("[0-9][0-9]_*.py"))
    return sorted((load_exercise_file(p) for p in files), key=lambda ex: ex.lesson)


# -- criteria ------------------------------------------------------------------------------------
def _stopped(rec: Recording) -> str:
    return f"the run stopped at t = {rec.column('t')[-1]:.2f} s ({rec.status}): {rec.message}"


def _after(rec: Recording, t0: float) -> np.ndarray | None:
    """Rows at t >= t0, or None when the run stopped before t0 or before its end."""
    t = rec.column("t")
    if rec.status != "ok" or t[-1] < t0:
        return None
    return t >= t0


def runs_without_error(scenario: Scenario, what: str) -> Measure:
    """The file runs the scenario with no exception, wrong shape or non-finite value."""

    def measure(runs: Runs) -> tuple[bool, str]:
        rec = runs.student(scenario)
        if rec.status == "controller_error":
            return False, rec.message
        if rec.status == "ok":
            return True, f"{what}: {rec.message}"
        return True, f"{what}: no error from your file (the run itself stopped: {rec.message})"

    return measure


def tracks(scenario: Scenario, after: float, tol: float, hint: str) -> Measure:
    """max |e_ee| and |e_p| over t >= after stay within tol [m]."""

    def measure(runs: Runs) -> tuple[bool, str]:
        rec = runs.student(scenario)
        rows = _after(rec, after)
        if rows is None:
            return False, f"{_stopped(rec)}. {hint}"
        e = max(float(np.hypot(rec.column(f"e_x_{p}"), rec.column(f"e_y_{p}"))[rows].max()) for p in ("ee", "p"))
        verdict = f"max |e_ee|, |e_p| over t >= {after:g} s = {e:.2e} m (limit {tol:g} m)"
        return (True, verdict) if e <= tol else (False, f"{verdict}. {hint}")

    return measure


def estimates_force(scenario: Scenario, by: float, tol: float, hint: str) -> Measure:
    """F_hat stays within tol [N] of F from t = by on."""

    def measure(runs: Runs) -> tuple[bool, str]:
        rec = runs.student(scenario)
        rows = _after(rec, by)
        if rows is None:
            return False, f"{_stopped(rec)}. {hint}"
        err = np.hypot(rec.column("f_x") - rec.column("f_x_hat"), rec.column("f_y") - rec.column("f_y_hat"))
        worst = float(err[rows].max())
        verdict = f"max |F - F_hat| over t >= {by:g} s = {worst:.3g} N (limit {tol:g} N)"
        return (True, verdict) if worst <= tol else (False, f"{verdict}. {hint}")

    return measure


def gives_way(scenario: Scenario, rel: float, hint: str) -> Measure:
    """Holding still under a constant force, e_ee at the end is -F/(Lambda K) within rel."""

    def measure(runs: Runs) -> tuple[bool, str]:
        rec = runs.student(scenario)
        if _after(rec, scenario.duration) is None:
            return False, f"{_stopped(rec)}. {hint}"
        F = np.array([scenario.force_x, scenario.force_y])
        predicted = -F / (scenario.lam[0] * scenario.K[0])
        e = rec.columns("e_x_ee", "e_y_ee")[-1]
        off = float(np.linalg.norm(e - predicted) / np.linalg.norm(predicted))
        verdict = (
            f"e_ee at {scenario.duration:g} s = [{e[0]:.4f}, {e[1]:.4f}] m against -F/(ΛK) = "
            f"[{predicted[0]:.4f}, {predicted[1]:.4f}] m: off by {100 * off:.2g} % (limit {100 * rel:g} %)"
        )
        return (True, verdict) if off <= rel else (False, f"{verdict}. {hint}")

    return measure


def agrees_with(
    controller: str, scenarios: Sequence[Scenario], columns: Sequence[str], tol: float, hint: str
) -> Measure:
    """The recorded columns equal the built-in controller's over the same runs, within tol."""

    def measure(runs: Runs) -> tuple[bool, str]:
        worst, where = 0.0, ""
        for sc in scenarios:
            rec, ref = runs.student(sc), runs.builtin(sc, controller)
            if rec.status != ref.status or rec.data.shape != ref.data.shape:
                return False, f"the built-in `{controller}` completes this run, yours does not: {_stopped(rec)}. {hint}"
            diff = np.abs(rec.columns(*columns) - ref.columns(*columns))
            if diff.max() > worst:
                row, col = (int(i) for i in np.unravel_index(int(np.argmax(diff)), diff.shape))
                first = int(np.argmax((diff > tol).any(axis=1)))
                worst = float(diff.max())
                where = f" ({columns[col]} at t = {rec.column('t')[row]:.2f} s; first above {tol:g} at t = "
                where += f"{rec.column('t')[first]:.2f} s)"
        verdict = f"largest difference from the built-in `{controller}` in {', '.join(columns)}: {worst:.2e}"
        return (True, f"{verdict} (limit {tol:g})") if worst <= tol else (False, f"{verdict}{where}. {hint}")

    return measure
