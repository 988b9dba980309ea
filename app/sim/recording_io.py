"""Reading recordings back: a CSV of `mm-lab run --out` or the app's *Download CSV* to a SavedRun.

The file is `Recording.write_csv`'s: comment lines (`# scenario: {json}` required, `# status: ...`
optional), the header `COLUMNS`, then one row of len(COLUMNS) numbers per log step, every row
ending in a newline. Anything else is refused with one `RecordingFileError` that says what is
wrong and where (a truncated download, an edited header, a file that is not a recording).
A diverged run's last rows may hold nan or inf where the robot's pose is: the rows from the first
such one on are dropped (`SavedRun.cut` says so), since nothing can be drawn from them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.control.controllers import ControllerSpec, ForceSource, is_controller_file
from app.errors import MMLabError
from app.sim.recorder import COLUMN_INDEX, COLUMNS, DRAWN_COLUMNS, Recording
from app.sim.scenario import Scenario

#: Refuse files larger than this before reading them (a 60 s app download is ~3 MB) [bytes].
MAX_BYTES = 200_000_000
#: Comment lines allowed above the header (write_csv writes 3).
MAX_COMMENT_LINES = 50
_SCENARIO, _STATUS, _PLANT, _CONTROLLER = "# scenario: ", "# status: ", "# plant: ", "# controller: "
_DRAWN = np.array([COLUMN_INDEX[c] for c in DRAWN_COLUMNS])


class RecordingFileError(MMLabError):
    """A file that is not a complete mm-lab recording (the message names the file and the problem)."""


@dataclass(frozen=True)
class SavedRun:
    """A recording read from a file, with its scenario validated."""

    recording: Recording
    scenario: Scenario
    name: str  #: the file it came from (for titles and messages)
    cut: str | None = None  #: why the file's last rows were dropped (not finite), or None

    @property
    def duration(self) -> float:
        """Simulated seconds the rows span [s]."""
        t = self.recording.data[:, 0]
        return float(t[-1] - t[0])


def read_recording(path: str | Path) -> SavedRun:
    """Read an mm-lab recording CSV; RecordingFileError (one line) if it is not one."""
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise RecordingFileError(f"cannot read {path}: {exc.strerror or exc}") from None
    if not path.is_file():
        raise RecordingFileError(f"{path} is not a file")
    if size > MAX_BYTES:
        raise RecordingFileError(f"{path} is {size / 1e6:.0f} MB, larger than any mm-lab recording")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordingFileError(f"cannot read {path}: {exc.strerror or exc}") from None
    return parse_recording(data, str(path))


def parse_recording(data: bytes, name: str) -> SavedRun:
    """Parse the bytes of a recording CSV (`name` is used in messages only)."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise RecordingFileError(f"{name} is not an mm-lab recording (not a text file)") from None
    if not text.strip():
        raise RecordingFileError(f"{name} is empty")
    lines = text.split("\n")
    n_comments = 0
    while n_comments < len(lines) and lines[n_comments].startswith("#"):
        n_comments += 1
    comments = lines[: min(n_comments, MAX_COMMENT_LINES)]
    scenario_dict = _scenario_dict(comments, name)
    status, message = _status(comments)
    if n_comments >= len(lines) or lines[n_comments].strip() == "":
        raise RecordingFileError(f"{name} has no column header after its comment lines (a truncated file?)")
    _check_header(lines[n_comments].strip().split(","), name, n_comments + 1)
    rows = _rows(lines[n_comments + 1 :], name, first_line=n_comments + 2)
    try:
        scenario = Scenario.from_dict(scenario_dict)
    except MMLabError as exc:
        raise RecordingFileError(f"{name}: its '# scenario:' line is not a valid scenario: {exc}") from None
    _check_complete(rows, scenario, status, name)
    rows, cut = _finite_rows(rows, name, first_line=n_comments + 2)
    spec = _file_spec(comments, scenario.controller)
    recording = Recording(rows, scenario_dict, status, message, _plant_psi(comments, name), spec)
    return SavedRun(recording, scenario, name, cut)


def _finite_rows(rows: np.ndarray, name: str, first_line: int) -> tuple[np.ndarray, str | None]:
    """The rows up to the first one whose pose is not finite, and why the rest went (None: all kept)."""
    bad = ~np.isfinite(rows[:, _DRAWN])
    if not bad.any():
        return rows, None
    i = int(np.argmax(bad.any(axis=1)))
    column = DRAWN_COLUMNS[int(np.argmax(bad[i]))]
    what = f"line {first_line + i}: {column} = {rows[i, COLUMN_INDEX[column]]:g}"
    if i == 0:
        raise RecordingFileError(f"{name} {what} in its first row: nothing in it can be drawn")
    return rows[:i], f"its rows from t = {rows[i, 0]:.3f} s on are not finite ({what}) and are not shown"


def _file_spec(comments: list[str], controller: str) -> ControllerSpec | None:
    """A controller file's recorded `name` from its '# controller: "name" from path' line (never loaded)."""
    line = next((c for c in comments if c.startswith(_CONTROLLER)), None)
    if line is None or not is_controller_file(controller):
        return None
    try:
        title, _ = json.JSONDecoder().raw_decode(line[len(_CONTROLLER) :])
    except json.JSONDecodeError:
        return None  # a hand-edited line: the scenario still names the file
    if not isinstance(title, str):
        return None
    shown = Path(controller).name
    return ControllerSpec(controller, ForceSource.NONE, False, title, f"a controller file, {shown}", from_file=True)


def _check_complete(rows: np.ndarray, scenario: Scenario, status: str, name: str) -> None:
    """A run that says it completed must reach its scenario's duration (else rows were cut at a newline)."""
    t_end = float(rows[-1, 0])
    if status == "ok" and t_end < scenario.duration - 1.5 * scenario.log_dt:
        raise RecordingFileError(
            f"{name} ends at t = {t_end:g} s, before its scenario's {scenario.duration:g} s, yet its status "
            "says the run completed (a truncated file?)"
        )


def _scenario_dict(comments: list[str], name: str) -> dict[str, object]:
    line = next((c for c in comments if c.startswith(_SCENARIO)), None)
    if line is None:
        raise RecordingFileError(
            f"{name} is not an mm-lab recording: it has no '# scenario:' line "
            "(write one with `mm-lab run --out FILE.csv` or the app's Download CSV)"
        )
    try:
        found = json.loads(line[len(_SCENARIO) :])
    except json.JSONDecodeError as exc:
        raise RecordingFileError(f"{name}: its '# scenario:' line is not valid JSON ({exc.msg})") from None
    if not isinstance(found, dict):
        raise RecordingFileError(f"{name}: its '# scenario:' line is not a JSON object")
    return found


def _plant_psi(comments: list[str], name: str) -> tuple[float, ...] | None:
    """The plant's Psi from a '# plant:' line (recordings since it was added), else None."""
    line = next((c for c in comments if c.startswith(_PLANT)), None)
    if line is None:
        return None
    try:
        psi = tuple(float(v) for v in json.loads(line[len(_PLANT) :])["psi"])
    except (json.JSONDecodeError, KeyError, TypeError, ValueError):
        raise RecordingFileError(f"{name}: its '# plant:' line does not hold the plant's 8 parameters") from None
    if len(psi) != 8:
        raise RecordingFileError(f"{name}: its '# plant:' line holds {len(psi)} parameters, not 8")
    return psi


def _status(comments: list[str]) -> tuple[str, str]:
    line = next((c for c in comments if c.startswith(_STATUS)), None)
    if line is None:
        return "unknown", ""
    status, _, message = line[len(_STATUS) :].strip().partition(": ")
    return status, message


def _check_header(header: list[str], name: str, line_no: int) -> None:
    if tuple(header) == COLUMNS:
        return
    missing = [c for c in COLUMNS if c not in header]
    extra = [c for c in header if c not in COLUMNS]
    if missing or extra:
        what = "; ".join(
            part
            for part in (
                f"missing {_few(missing)}" if missing else "",
                f"unknown {_few(extra)}" if extra else "",
            )
            if part
        )
    else:
        what = "the columns are in another order"
    raise RecordingFileError(f"{name} line {line_no}: not the mm-lab column header ({what})")


def _few(names: list[str], n: int = 4) -> str:
    shown = ", ".join(names[:n])
    return shown + (f" and {len(names) - n} more" if len(names) > n else "")


def _rows(lines: list[str], name: str, first_line: int) -> np.ndarray:
    """The numeric rows; every row complete, finite times increasing, the last one newline-terminated."""
    if lines and lines[-1] == "":
        lines = lines[:-1]  # the newline that ends the last row
    elif lines:
        raise RecordingFileError(
            f"{name} line {first_line + len(lines) - 1} is cut off (no newline at the end: a truncated file?)"
        )
    if not lines:
        raise RecordingFileError(f"{name} holds no rows (a truncated file?)")
    n = len(COLUMNS)
    out = np.empty((len(lines), n))
    for i, line in enumerate(lines):
        fields = line.split(",")
        if len(fields) != n:
            raise RecordingFileError(
                f"{name} line {first_line + i} has {len(fields)} values, expected {n} (a truncated or edited file?)"
            )
        try:
            out[i] = [float(v) for v in fields]
        except ValueError:
            bad = next(v for v in fields if not _is_number(v))
            raise RecordingFileError(f"{name} line {first_line + i}: {bad.strip()[:20]!r} is not a number") from None
    t = out[:, 0]
    if not np.all(np.isfinite(t)):
        i = int(np.argmax(~np.isfinite(t)))
        raise RecordingFileError(f"{name} line {first_line + i}: time t = {t[i]:g} is not a finite number")
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0)) + 1
        raise RecordingFileError(f"{name} line {first_line + i}: time t = {t[i]:g} does not follow {t[i - 1]:g}")
    return out


def _is_number(value: str) -> bool:
    try:
        float(value)
    except ValueError:
        return False
    return True


__all__ = ["MAX_BYTES", "RecordingFileError", "SavedRun", "parse_recording", "read_recording"]
