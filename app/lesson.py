"""Lesson: a piece of the paper a student runs — text, the scenario it loads, and a checked claim.

A lesson file in `lessons/` defines `LESSON = Lesson(...)` and ends with
`if __name__ == "__main__": raise SystemExit(lesson_main(LESSON))` (`app.cli.lesson_main`). Run headless
(`python lessons/<file>.py --headless`) it measures its claim, prints the numbers and exits
non-zero if the claim fails; without `--headless` it opens the live app on that lesson.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

from app.sim.scenario import Scenario


@dataclass(frozen=True)
class Verdict:
    """What a lesson's check measured, and whether its claim holds."""

    passed: bool
    measured: dict[str, float]
    explanation: str


@dataclass(frozen=True)
class Lesson:
    """One lesson: what the student reads and does, what the app loads, what is checked."""

    number: int
    slug: str
    title: str
    text: str  #: markdown (Unicode math: viser renders no LaTeX)
    scenario: Scenario  #: what the app loads when the lesson is chosen
    claim: str  #: the observable result, one sentence
    check: Callable[[], Verdict] = field(repr=False)  #: runs headless and measures the claim
    challenge_bound: float | None = None  #: the app scores |e_ee| <= this [m] while pushed (app.sim.challenge)


def lessons_dir() -> Path:
    """The folder holding the lesson files (inside the installed package too)."""
    import lessons

    return Path(lessons.__file__).resolve().parent


T = TypeVar("T")


def load_defined(path: Path, module_name: str, name: str, kind: type[T]) -> T:
    """The object `name` (of type `kind`) that one of the project's own files defines (lessons, exercises)."""
    spec = importlib.util.spec_from_file_location(module_name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    found = getattr(module, name, None)
    if not isinstance(found, kind):
        raise ImportError(f"{path} defines no {name} = {kind.__name__}(...)")
    return found


def load_lesson_file(path: Path) -> Lesson:
    """The LESSON defined by one lesson file."""
    return load_defined(path, f"lessons._{path.stem}", "LESSON", Lesson)


def discover_lessons() -> list[Lesson]:
    """Every lesson in lessons/, by number."""
    files = sorted(p for p in lessons_dir().glob("[0-9][0-9]_*.py"))
    return sorted((load_lesson_file(p) for p in files), key=lambda lesson: lesson.number)


def report(lesson: Lesson, verdict: Verdict) -> str:
    """The headless printout: claim, measurements, verdict."""
    lines = [f"Lesson {lesson.number}: {lesson.title}", f"claim: {lesson.claim}"]
    lines += [f"  {k} = {v:.6g}" for k, v in verdict.measured.items()]
    lines.append(f"{'PASS' if verdict.passed else 'FAIL'}: {verdict.explanation}")
    return "\n".join(lines)
