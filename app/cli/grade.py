"""`mm-lab grade FILE.py --lesson LESSON [--results results.json]`: an exercise's graded criteria.

Prints a table, writes Gradescope's results JSON with --results, exits 0 only with full marks (1
otherwise, also when the file does not load: the results then say why, with 0 points). The file runs
supervised (app.sim.supervisor) and the whole grade within --time-limit, so the results JSON is
written whatever the file does. --criteria adds a teacher's (hidden) criteria. Several submissions,
a folder, a glob or a class option grade a class instead (app.cli.grade_class).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
from typing import Any

from app.cli.common import add_supervision_options, apply_supervision, check_writable, warn_if_compiling
from app.cli.grade_class import add_class_options, cmd_grade_class, is_class_grade
from app.errors import MMLabError


def register(sub: Any) -> None:
    """Add `grade` to the subcommands."""
    gr = sub.add_parser("grade", help="grade a controller file on a lesson's exercise (Gradescope's results JSON)")
    gr.add_argument(
        "files",
        nargs="+",
        metavar="SUBMISSION",
        help="the student's controller file (FILE.py); or a class: files, folders (Gradescope's export), globs",
    )
    gr.add_argument("--lesson", required=True, metavar="LESSON", help="lesson number, slug or file name")
    gr.add_argument("--results", metavar="FILE.json", help="write Gradescope's results.json here")
    gr.add_argument("--quiet", action="store_true", help="print only the score")
    gr.add_argument(
        "--time-limit",
        type=float,
        default=300.0,
        metavar="S",
        help="the whole grade's time limit; criteria not measured by then score 0; default %(default)g s",
    )
    gr.add_argument(
        "--criteria",
        metavar="FILE.py",
        help="a teacher's criteria file adding CRITERIA = (Graded(...), ...), hidden tests among them",
    )
    add_supervision_options(gr)
    add_class_options(gr)
    gr.set_defaults(func=cmd_grade)


def write_results(path: Path, results: dict[str, Any]) -> None:
    """Gradescope's results JSON, written whole or not at all (a temporary file, then renamed)."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(results, indent=2))
    os.replace(tmp, path)


def cmd_grade(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """mm-lab grade."""
    from app.control.student import describe
    from app.grading import Result, grade, gradescope, table
    from app.sim.supervisor import current

    try:
        check_criteria(args)
        if is_class_grade(args):
            if args.results:
                raise MMLabError("--results is one file's results JSON; for a class, use --results-dir DIR")
            apply_supervision(args)
            return cmd_grade_class(args, parser)
        ex = exercise(args)
        path = Path(args.files[0])
        if path.suffix != ".py" or not path.is_file():
            raise MMLabError(f"{path}: no such controller file (a .py file)")
        if args.results:
            check_writable(Path(args.results))
        apply_supervision(args)
    except MMLabError as exc:
        parser.error(str(exc))
    warn_if_compiling(args.quiet, controller_file=True)
    limits = current().until(args.time_limit, f"the grade's time limit of {args.time_limit:g} s")
    try:
        results = grade(ex, path, limits)
    except BaseException as exc:  # never a grade without results: every criterion 0, with why
        results = [
            Result(c.name, 0.0, float(c.points), f"not graded: {describe(exc)}", c.visibility) for c in ex.criteria
        ]
        if args.results:
            write_results(Path(args.results), gradescope(results))
        raise
    if args.results:
        write_results(Path(args.results), gradescope(results))
    report = table(results)
    if args.quiet:
        print(report.splitlines()[-1])
    else:
        print(f"Lesson {ex.lesson} exercise: {ex.title}\nfile: {path}\n{report}")
    return 0 if all(r.score == r.max_score for r in results) else 1


def check_criteria(args: argparse.Namespace) -> None:
    """A --criteria file that exists, a positive --time-limit (before anything runs)."""
    if args.criteria is not None and not (Path(args.criteria).suffix == ".py" and Path(args.criteria).is_file()):
        raise MMLabError(f"--criteria: {args.criteria}: no such criteria file (a .py file)")
    if not (math.isfinite(args.time_limit) and args.time_limit > 0):
        raise MMLabError(f"--time-limit must be a positive number of seconds, got {args.time_limit:g}")


def exercise(args: argparse.Namespace) -> Any:
    """The lesson's exercise with --criteria's criteria; MMLabError if the criteria file does not load."""
    from app.grade_jobs import exercise_of

    try:
        return exercise_of(args.lesson, args.criteria)
    except MMLabError:
        raise
    except Exception as exc:  # the teacher's file: its error, one line
        raise MMLabError(f"--criteria: {args.criteria} does not load: {type(exc).__name__}: {exc}") from None
