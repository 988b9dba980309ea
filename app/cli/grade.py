"""`mm-lab grade FILE.py --lesson LESSON [--results results.json]`: an exercise's graded criteria.

Prints a table, writes Gradescope's results JSON with --results, exits 0 only with full marks (1
otherwise, also when the file does not load: the results then say why, with 0 points).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from app.cli.common import check_writable, warn_if_compiling
from app.errors import MMLabError


def register(sub: Any) -> None:
    """Add `grade` to the subcommands."""
    gr = sub.add_parser("grade", help="grade a controller file on a lesson's exercise (Gradescope's results JSON)")
    gr.add_argument("file", metavar="FILE.py", help="the student's controller file")
    gr.add_argument("--lesson", required=True, metavar="LESSON", help="lesson number, slug or file name")
    gr.add_argument("--results", metavar="FILE.json", help="write Gradescope's results.json here")
    gr.add_argument("--quiet", action="store_true", help="print only the score")
    gr.set_defaults(func=cmd_grade)


def cmd_grade(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """mm-lab grade."""
    from app.cli.exercise import find_exercise
    from app.grading import grade, gradescope, table

    try:
        ex = find_exercise(args.lesson)
        path = Path(args.file)
        if path.suffix != ".py" or not path.is_file():
            raise MMLabError(f"{path}: no such controller file (a .py file)")
        if args.results:
            check_writable(Path(args.results))
    except MMLabError as exc:
        parser.error(str(exc))
    warn_if_compiling(args.quiet)
    results = grade(ex, path)
    if args.results:
        Path(args.results).write_text(json.dumps(gradescope(results), indent=2))
    report = table(results)
    if args.quiet:
        print(report.splitlines()[-1])
    else:
        print(f"Lesson {ex.lesson} exercise: {ex.title}\nfile: {path}\n{report}")
    return 0 if all(r.score == r.max_score for r in results) else 1
