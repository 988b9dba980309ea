"""One submission's grade as a job for the sweeps' engines (local processes or Dask): picklable in and out.

`grade_job` runs in an engine's worker process, supervised as `mm-lab grade` is (each run of the file
in a worker process of its own, the whole grade within the time limit), and never raises: whatever
the submission does, it gives a `GradeRow` with every criterion's points and why they were lost.
"""

from __future__ import annotations

import multiprocessing
import time
from dataclasses import dataclass
from pathlib import Path

from app.grading import Exercise, Result, find_exercise, grade, load_criteria, with_criteria
from app.sim.supervisor import Supervision


@dataclass(frozen=True)
class GradeJob:
    """What a worker needs to grade one submission (names and numbers only: sent to other machines)."""

    index: int
    id: str
    path: str | None  #: the controller file (None: the submission has none)
    problem: str  #: why there is no file
    lesson: str  #: as --lesson names it
    criteria: str | None  #: a teacher's criteria file (--criteria)
    call_seconds: float
    memory_mb: float
    time_limit: float  #: the whole grade's [s]


@dataclass(frozen=True)
class GradeRow:
    """One submission's grade: its criteria's results and the wall time it took."""

    index: int
    id: str
    file: str
    results: tuple[Result, ...]
    wall_s: float

    @property
    def total(self) -> float:
        """Points scored."""
        return sum(r.score for r in self.results)


def exercise_of(lesson: str, criteria: str | None) -> Exercise:
    """The lesson's exercise with the teacher's criteria added."""
    ex = find_exercise(lesson)
    return ex if criteria is None else with_criteria(ex, load_criteria(Path(criteria)))


def zero(exercise: Exercise, why: str) -> tuple[Result, ...]:
    """Every criterion at 0 points, with the same reason."""
    return tuple(Result(c.name, 0.0, float(c.points), why, c.visibility) for c in exercise.criteria)


def _allow_children() -> None:
    """Let a daemonic process (a Dask worker) start the file's supervised workers.

    multiprocessing refuses children to a daemonic process lest they outlive it; the supervised
    workers are daemonic themselves, killed after each run and with the process that started them.
    """
    process = multiprocessing.current_process()
    if process.daemon:
        process._config["daemon"] = False  # type: ignore[attr-defined]


def prepare_worker() -> None:
    """Ready an engine's worker to grade: children allowed, the supervised workers' forkserver warm."""
    from app.sim.supervisor import start_warm

    _allow_children()
    start_warm()


def grade_job(job: GradeJob) -> GradeRow:
    """Grade one submission under the job's limits; a failure of the grade itself is 0 points with why."""
    from app.control.student import describe

    t0 = time.perf_counter()
    exercise = exercise_of(job.lesson, job.criteria)
    limits = Supervision(call_seconds=job.call_seconds, memory_mb=job.memory_mb).until(
        job.time_limit, f"the grade's time limit of {job.time_limit:g} s"
    )
    if job.path is None:
        results = zero(exercise, job.problem)
    else:
        try:
            _allow_children()
            results = tuple(grade(exercise, job.path, limits))
        except Exception as exc:  # the file's own failures are its results already; this is any other
            results = zero(exercise, f"not graded: {describe(exc)}")
    return GradeRow(job.index, job.id, job.path or "", results, time.perf_counter() - t0)
