"""A class's submissions from files, folders and globs, Gradescope's *Download submissions* layout included.

A `.py` file is one submission (its id: the file name without `.py`). A folder's own `.py` files are
one submission each; each of its sub-folders is one student's (Gradescope exports `submission_ID/`
folders: the id is ID, or the folder's name), whose controller file is its only `.py` file, else the
one named as the exercise's template, else the one that defines `control`. A student folder with no
such file is still a submission (`path` None, `problem` saying why), graded 0 with that reason.
"""

from __future__ import annotations

import glob
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from app.errors import MMLabError

#: Gradescope's export names each submission's folder `submission_<number>`.
_GRADESCOPE = re.compile(r"submission_(?P<id>.+)")
_GLOB = re.compile(r"[*?\[]")


@dataclass(frozen=True)
class Submission:
    """One student's submission: an id, the controller file (None: none found) and why not."""

    id: str
    path: Path | None
    problem: str = ""


def _skipped(name: str) -> bool:
    return name.startswith((".", "__"))


def _student_id(folder: Path) -> str:
    match = _GRADESCOPE.fullmatch(folder.name)
    return match["id"] if match else folder.name


def _pick(folder: Path, template: str) -> Submission:
    """The controller file of one student's folder."""
    sid = _student_id(folder)
    files = sorted(p for p in folder.rglob("*.py") if not any(_skipped(q) for q in p.relative_to(folder).parts))
    if len(files) == 1:
        return Submission(sid, files[0])
    named = [p for p in files if p.name == template]
    if len(named) == 1:
        return Submission(sid, named[0])
    defining = [p for p in files if re.search(r"^def control\(", _text(p), re.M)]
    if len(defining) == 1:
        return Submission(sid, defining[0])
    if not files:
        return Submission(sid, None, f"{folder}: no .py file in the submission")
    names = ", ".join(p.name for p in files)
    return Submission(sid, None, f"{folder}: cannot tell which file to grade ({names}); name it {template}")


def _text(path: Path) -> str:
    try:
        return path.read_text(errors="replace")
    except OSError:
        return ""


def _expand(arg: str) -> list[Path]:
    if _GLOB.search(arg):
        found = sorted(Path(p) for p in glob.glob(arg, recursive=True))
        if not found:
            raise MMLabError(f"{arg}: no file matches")
        return found
    path = Path(arg)
    if not path.exists():
        raise MMLabError(f"{arg}: no such file or folder")
    return [path]


def _in_folder(folder: Path, template: str) -> Iterable[Submission]:
    for entry in sorted(folder.iterdir()):
        if _skipped(entry.name):
            continue
        if entry.is_dir():
            yield _pick(entry, template)
        elif entry.suffix == ".py":
            yield Submission(entry.stem, entry)


def find_submissions(args: Sequence[str], template: str) -> list[Submission]:
    """Every submission the arguments name, in order, each id unique (a repeated one gets `#2`, `#3`...)."""
    found: list[Submission] = []
    for arg in args:
        for path in _expand(arg):
            if path.is_dir():
                found.extend(_in_folder(path, template))
            elif path.suffix == ".py":
                found.append(Submission(path.stem, path))
            else:
                raise MMLabError(f"{path}: not a controller file (.py) or a folder of submissions")
    seen: dict[str, int] = {}
    unique: list[Submission] = []
    files: set[Path] = set()
    for sub in found:
        if sub.path is not None:
            if sub.path.resolve() in files:  # named twice (a folder and a glob): graded once
                continue
            files.add(sub.path.resolve())
        n = seen[sub.id] = seen.get(sub.id, 0) + 1
        unique.append(sub if n == 1 else Submission(f"{sub.id}#{n}", sub.path, sub.problem))
    if not unique:
        raise MMLabError(f"no submissions in {' '.join(args)}")
    return unique
