"""`mm-lab exercise LESSON [--init FILE.py]`: a lesson's exercise, and its template to fill in."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from app.atomic import write_text
from app.errors import MMLabError


def register(sub: Any) -> None:
    """Add `exercise` to the subcommands."""
    ex = sub.add_parser("exercise", help="a lesson's exercise: what to implement, its graded criteria, its template")
    ex.add_argument("lesson", metavar="LESSON", help="lesson number, slug or file name (3, 5, 7, force_estimation)")
    ex.add_argument("--init", metavar="FILE.py", help="write the template to FILE.py (your controller file)")
    ex.add_argument("--force", action="store_true", help="with --init: overwrite FILE.py if it exists")
    ex.set_defaults(func=cmd_exercise)


def find_exercise(name: str) -> Any:
    """The exercise of the lesson a LESSON argument names (number, slug or NN_slug)."""
    from app.grading import find_exercise as find

    return find(name)


def cmd_exercise(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """mm-lab exercise."""
    try:
        ex = find_exercise(args.lesson)
        if args.init:
            out = Path(args.init)
            if out.suffix != ".py":
                raise MMLabError(f"--init: {out} must end in .py (a controller file)")
            if out.exists() and not args.force:
                raise MMLabError(f"--init: {out} exists; choose another name or add --force to overwrite it")
            try:
                write_text(out, ex.template.read_text())
            except OSError as exc:
                raise MMLabError(f"--init: cannot write {out}: {exc.strerror}") from None
    except MMLabError as exc:
        parser.error(str(exc))
    print(f"Lesson {ex.lesson} exercise: {ex.title}")
    print(ex.task)
    print(f"graded criteria ({ex.max_points:g} points):")
    for c in ex.criteria:
        print(f"  {c.points:>2g}  {c.name}")
    target = args.init or "FILE.py"
    if args.init:
        print(f"wrote {args.init}: fill in the part marked YOUR PART, then")
    else:
        print(f"start with: mm-lab exercise {ex.lesson} --init {target}, then")
    print(f"  mm-lab run --controller {target}            # run it headless (CSV with --out)")
    print(f"  mm-lab grade {target} --lesson {ex.lesson}  # grade it")
    return 0
