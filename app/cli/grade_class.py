"""`mm-lab grade SUBMISSIONS... --lesson N --out grades.csv`: a whole class, in parallel, supervised.

Every submission (files, folders, globs; Gradescope's export of per-student folders) is graded as
`mm-lab grade FILE` grades one, as a job on the sweeps' engines (local processes or a Dask cluster);
a submission that fails in any way is a row with its points and why. Writes grades.csv, a results
JSON per submission with --results-dir, the class's figure with --figure; prints the statistics.
"""

from __future__ import annotations

import argparse
import contextlib
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.atomic import atomic_open
from app.cli.common import check_output_dir, check_writable, engine_for, warn_if_compiling
from app.errors import MMLabError

if TYPE_CHECKING:
    from app.grade_jobs import GradeJob, GradeRow
    from app.grading import Exercise

#: Options that only a class grade takes (any of them makes `grade FILE` a class grade of one).
CLASS_OPTIONS = ("out", "results_dir", "figure", "workers", "dask")


def add_class_options(parser: argparse.ArgumentParser) -> None:
    """--out, --results-dir, --figure, --workers | --dask."""
    g = parser.add_argument_group("a class (several submissions, a folder, a glob, or any of these options)")
    g.add_argument(
        "--out", metavar="FILE.csv", help="one row per submission: id, file, total, points, why lost, wall_s"
    )
    g.add_argument("--results-dir", metavar="DIR", help="write each submission's Gradescope results JSON (ID.json)")
    g.add_argument("--figure", metavar="FILE.png", help="the distribution of totals and each criterion's pass rate")
    engine = g.add_mutually_exclusive_group()
    engine.add_argument("--workers", type=int, metavar="N", help="local processes (default: all cores)")
    engine.add_argument("--dask", metavar="tcp://HOST:PORT", help="grade on a running Dask distributed scheduler")


def is_class_grade(args: argparse.Namespace) -> bool:
    """Whether the command line asks for a class grade rather than `grade FILE` alone."""
    if len(args.files) > 1 or any(getattr(args, name) is not None for name in CLASS_OPTIONS):
        return True
    return Path(args.files[0]).is_dir() or bool(re.search(r"[*?\[]", args.files[0]))


def _check_outputs(args: argparse.Namespace) -> None:
    for out in (args.out, args.figure):
        if out:
            check_writable(Path(out))
    if args.results_dir:
        check_output_dir("--results-dir", args.results_dir, "results.json")


def _jobs(args: argparse.Namespace, exercise: Exercise) -> list[GradeJob]:
    from app.grade_jobs import GradeJob
    from app.submissions import find_submissions

    subs = find_submissions(args.files, exercise.template.name)
    return [
        GradeJob(
            i,
            s.id,
            None if s.path is None else str(s.path),
            s.problem,
            args.lesson,
            None if args.criteria is None else str(Path(args.criteria).resolve()),
            args.call_limit,
            args.memory_limit,
            args.time_limit,
        )
        for i, s in enumerate(subs)
    ]


def _result_name(sid: str) -> str:
    return re.sub(r"[^A-Za-z0-9._@+-]+", "_", sid).lstrip(".") or "_"


def _progress(done: int, total: int, row: GradeRow, full: float, tty: bool) -> None:
    line = f"graded {done}/{total}: {row.id} {row.total:g}/{full:g} ({row.wall_s:.1f} s)"
    if tty:
        width = 24
        bar = "#" * round(width * done / total)
        sys.stderr.write(f"\r\033[K[{bar:.<{width}}] {line}" + ("\n" if done == total else ""))
    else:
        sys.stderr.write(line + "\n")
    sys.stderr.flush()


def _run(args: argparse.Namespace, exercise: Exercise, jobs: Sequence[GradeJob], engine: Any) -> list[GradeRow]:
    """Every job on the (entered) engine; a job the engine lost (a dead worker) is a row of 0 points."""
    from app.cli.grade import write_results
    from app.control.student import describe
    from app.grade_jobs import GradeRow, grade_job, zero
    from app.grading import gradescope

    full = exercise.max_points
    rows: list[GradeRow] = []
    tty = sys.stderr.isatty()
    for job, got in engine.imap(grade_job, jobs):
        if isinstance(got, GradeRow):
            row = got
        else:
            why = f"not graded: the grading worker failed: {describe(got)}"
            row = GradeRow(job.index, job.id, job.path or "", zero(exercise, why), 0.0)
        rows.append(row)
        if args.results_dir:
            write_results(Path(args.results_dir) / f"{_result_name(row.id)}.json", gradescope(row.results))
        if not args.quiet:
            _progress(len(rows), len(jobs), row, full, tty)
    return sorted(rows, key=lambda r: r.index)


def cmd_grade_class(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """mm-lab grade SUBMISSIONS... (a class)."""
    from app.class_report import save_figure, summary, write_csv
    from app.cli.grade import exercise as exercise_of_args

    stack = contextlib.ExitStack()
    try:
        exercise = exercise_of_args(args)
        jobs = _jobs(args, exercise)
        _check_outputs(args)
        from app.grade_jobs import prepare_worker

        engine = engine_for("grade", args, len(jobs), prepare_worker)
        if not args.dask:
            warn_if_compiling(args.quiet)
        stack.enter_context(engine)
    except MMLabError as exc:
        parser.error(str(exc))
    t0 = time.perf_counter()
    with stack:
        try:
            rows = _run(args, exercise, jobs, engine)
        except KeyboardInterrupt:  # Ctrl-C: the grades in progress are dropped, the workers end now
            engine.stop()
            raise
    wall = time.perf_counter() - t0
    names = [c.name for c in exercise.criteria]
    if args.out:
        with atomic_open(args.out, newline="") as fh:
            write_csv(fh, names, rows)
    if args.figure:
        save_figure(rows, f"Lesson {exercise.lesson} exercise: {exercise.title}", Path(args.figure))
    if not args.quiet:
        rate = 60 * len(rows) / wall if wall > 0 else float("inf")
        print(
            f"Lesson {exercise.lesson} exercise: {exercise.title}\n"
            f"{len(rows)} submissions graded on {engine.name} in {wall:.1f} s ({rate:.1f} grades per minute)"
        )
        print(summary(rows))
    return 0
