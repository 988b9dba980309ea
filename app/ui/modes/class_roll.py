"""Lab mode's class roll: every seat admitted in this server's life, and what the teacher reads of each.

A `ClassRoll` holds one `SeatRecord` per seat ever admitted (numbered in join order), each with
the student's display name and a short history of its ‖e_ee‖ samples. `read_row` makes one
`SeatRow` of a seat from its session's latest `Snapshot` and attribute reads only: no lock a
simulation waits on, so a stalled or stopped seat never holds the class view up. Display names
come from browsers: `clean_name` bounds them, and only `app.ui.literal` shows them.
"""

from __future__ import annotations

import csv
import io
import math
import threading
import time
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.control.controllers import is_controller_file
from app.sim.recorder import COLUMN_INDEX as C
from app.ui.panel.links import LINK_SETTINGS

#: Longest display name kept [characters].
NAME_MAX = 40
#: The max of ‖e_ee‖ the class view shows is over this much wall time [s].
MAX_WINDOW = 5.0
#: ‖e_ee‖ samples kept per seat [s] (the class chart's width).
HISTORY_SECONDS = 60.0
#: Samples of every seat per second (the class view's sampler).
SAMPLE_HZ = 4.0

STATES = ("running", "paused", "stopped", "not advancing", "left")


def clean_name(text: object) -> str:
    """A display name as kept: one line, no control characters, at most NAME_MAX characters ('' if none)."""
    if not isinstance(text, str):
        return ""
    text = "".join(ch if ch.isprintable() else " " for ch in text[: 4 * NAME_MAX])
    return " ".join(text.split())[:NAME_MAX]


def controller_name(controller: str) -> str:
    """A controller as the class view names it: a built-in's name, a file's file name."""
    return Path(controller).name if is_controller_file(controller) else controller


def _number(value: Any) -> str:
    if isinstance(value, tuple):
        return ", ".join(f"{v:g}" for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def changed_settings(current: Any, base: Any) -> str:
    """The panel settings of `current` that differ from `base` (a lesson's), as 'K_f = 0.001, F_x = 30'."""
    out = []
    for s in LINK_SETTINGS:
        value = getattr(current, s.field)
        if value != getattr(base, s.field):
            shown = controller_name(value) if s.field == "controller" else _number(value)
            out.append(f"{s.label} = {shown}")
    return ", ".join(out)


def _norm(row: np.ndarray, a: str, b: str) -> float:
    return float(math.hypot(float(row[C[a]]), float(row[C[b]])))


@dataclass(frozen=True)
class SeatRow:
    """One row of the class table (what the teacher reads of one seat)."""

    number: int
    name: str  #: the display name (the student's text: show it through app.ui.literal only)
    lesson: str  #: '5' or '' (none)
    controller: str
    changed: str  #: settings that differ from its lesson's (or the server's start settings)
    state: str  #: one of STATES
    reason: str  #: why it stopped or does not advance ('' otherwise)
    t: float  #: simulated time [s]
    rtf: float  #: measured real-time factor
    e_ee: float  #: ‖e_ee‖ now [m] (inf once diverged)
    e_ee_max: float  #: max ‖e_ee‖ over the last MAX_WINDOW s [m]
    f_error: float  #: ‖F − F̂‖ now [N]
    score: float | None  #: the lesson's challenge score now (a lesson with a challenge), else None
    best_score: float | None  #: the best challenge score seen
    idle: float  #: seconds since the student last changed anything (or joined)
    connected: float  #: seconds connected

    @property
    def stopped(self) -> bool:
        """Stopped or not advancing: the teacher should look."""
        return self.state in ("stopped", "not advancing")


@dataclass
class SeatRecord:
    """One seat in the roll: its session and panel while connected, its last row after."""

    number: int
    client_id: int
    session: Any  #: app.ui.session.Session while connected, None once it left
    seat: Any  #: app.ui.panel.seat.Seat while connected, None once it left
    joined: float = field(default_factory=time.monotonic)
    name: str = ""
    left: float | None = None
    last: SeatRow | None = None
    best_score: float | None = None
    #: (time.monotonic(), ‖e_ee‖) samples, newest last
    samples: deque[tuple[float, float]] = field(default_factory=lambda: deque(maxlen=int(HISTORY_SECONDS * SAMPLE_HZ)))

    @property
    def label(self) -> str:
        """The name the teacher reads: the student's, or 'Seat N'."""
        return self.name or f"Seat {self.number}"

    @property
    def connected(self) -> bool:
        """Whether the seat is still in use."""
        return self.left is None


def read_row(record: SeatRecord, now: float | None = None) -> SeatRow:
    """The class-table row of a seat, from its session's latest snapshot (its last row once it left)."""
    now = time.monotonic() if now is None else now
    session = record.session
    if session is None or record.left is not None:
        last = record.last
        if last is None:
            return SeatRow(record.number, record.label, "", "", "", "left", "", 0, 0, 0, 0, 0, None, None, 0, 0)
        span = (record.left or now) - record.joined
        return SeatRow(**{**last.__dict__, "state": "left", "reason": "", "rtf": 0.0, "connected": span})
    commands = session.commands
    snap = session.runner.current()
    lesson = commands.lesson
    base = lesson.scenario if lesson is not None else commands.start
    if snap.stop is not None:
        state, reason = "stopped", snap.stop.message
    elif snap.stall is not None:
        state, reason = "not advancing", snap.stall
    elif snap.paused:
        state, reason = "paused", ""
    else:
        state, reason = "running", ""
    e_ee = _norm(snap.row, "e_x_ee", "e_y_ee")
    e_ee = e_ee if math.isfinite(e_ee) else math.inf
    f_err = math.hypot(
        float(snap.row[C["f_x"]] - snap.row[C["f_x_hat"]]), float(snap.row[C["f_y"]] - snap.row[C["f_y_hat"]])
    )
    recent = [e for t, e in list(record.samples) if now - t <= MAX_WINDOW]
    seat = record.seat
    score = getattr(getattr(seat, "lessons", None), "last_score", None)
    if lesson is None or lesson.challenge_bound is None:
        score = None
    if score is not None and (record.best_score is None or score > record.best_score):
        record.best_score = score
    touched = float(getattr(seat, "touched", 0.0) or 0.0)
    return SeatRow(
        number=record.number,
        name=record.label,
        lesson=str(lesson.number) if lesson is not None else "",
        controller=controller_name(commands.scenario.controller),
        changed=changed_settings(commands.scenario, base),
        state=state,
        reason=reason,
        t=float(snap.t),
        rtf=float(snap.rtf),
        e_ee=e_ee,
        e_ee_max=max([e_ee, *recent]),
        f_error=f_err if math.isfinite(f_err) else math.inf,
        score=score,
        best_score=record.best_score,
        idle=now - max(touched, record.joined),
        connected=now - record.joined,
    )


class ClassRoll:
    """Every seat admitted in this server's life, in join order; thread-safe."""

    def __init__(self, first: int = 1, stride: int = 1) -> None:
        self._lock = threading.Lock()  #: guards the lists only (never held while a seat is read)
        self._records: list[SeatRecord] = []
        self._by_client: dict[int, SeatRecord] = {}
        #: Seat numbers are first, first + stride, ... (process k of a lab on N processes: k + 1, stride N,
        #: so no two processes give the same number; app.ui.hall)
        self.first, self.stride = first, stride
        self._numbered = 0  #: seat numbers given so far
        self.version = 0  #: +1 whenever a seat joins or leaves

    def _number(self, k: int) -> int:
        return self.first + self.stride * (k - 1)

    def join(self, client_id: int, session: Any, seat: Any, name: str = "") -> SeatRecord:
        """A seat was admitted: its record, numbered in join order."""
        with self._lock:
            self._numbered += 1
            record = SeatRecord(self._number(self._numbered), client_id, session, seat, name=clean_name(name))
            self._records.append(record)
            self._by_client[client_id] = record
            self.version += 1
        return record

    def leave(self, client_id: int) -> None:
        """A seat's browser left: its last row is kept, its session let go."""
        with self._lock:
            record = self._by_client.pop(client_id, None)
        if record is None:
            return
        try:
            record.last = read_row(record)
        except Exception:  # a seat's last reading must not stop its leaving
            record.last = None
        record.left = time.monotonic()
        record.session = record.seat = None
        with self._lock:
            self.version += 1

    def resume(self, client_id: int, record: SeatRecord, session: Any, seat: Any) -> None:
        """A held seat's student is back (app.ui.page.seat_token): `record` (its number, name and history)
        now stands for this browser, and the record this browser got on arrival goes (its number too,
        when it was the last one given)."""
        with self._lock:
            fresh = self._by_client.pop(client_id, None)
            if fresh is not None and fresh is not record:
                self._records.remove(fresh)
                if fresh.number == self._number(self._numbered):
                    self._numbered -= 1
            record.client_id, record.session, record.seat = client_id, session, seat
            record.left = None
            self._by_client[client_id] = record
            self.version += 1

    def rename(self, client_id: int, name: object) -> str:
        """A student's display name (cleaned; '' restores 'Seat N'); returns what was kept."""
        record = self._by_client.get(client_id)
        kept = clean_name(name)
        if record is not None:
            record.name = kept
        return kept

    def get(self, client_id: int) -> SeatRecord | None:
        """The connected seat of this browser, or None."""
        return self._by_client.get(client_id)

    def connected(self) -> list[SeatRecord]:
        """The seats connected now, in join order."""
        with self._lock:
            return [r for r in self._records if r.left is None]

    def ever(self) -> list[SeatRecord]:
        """Every seat of this server's life, in join order."""
        with self._lock:
            return list(self._records)

    def sample(self, now: float | None = None) -> None:
        """Add every connected seat's ‖e_ee‖ now to its history (snapshots only)."""
        now = time.monotonic() if now is None else now
        for record in self.connected():
            session = record.session
            if session is None:
                continue
            try:
                e = _norm(session.runner.snapshot.row, "e_x_ee", "e_y_ee")
            except Exception:  # one seat that cannot be read must not stop the others' samples
                e = math.nan
            record.samples.append((now, e if math.isfinite(e) or math.isnan(e) else math.inf))


def pick_seats(text: object, numbers: Iterable[int]) -> list[int]:
    """The seat numbers a teacher typed ('all', '', or '1, 3 5'), among `numbers`."""
    known = list(numbers)
    words = str(text).replace(",", " ").split() if isinstance(text, str) else []
    if not words or any(w.lower() == "all" for w in words):
        return known
    picked = {int(w) for w in words if w.isdigit() and len(w) < 6}
    return [n for n in known if n in picked]


#: The class table's CSV columns.
CSV_COLUMNS = (
    "seat",
    "name",
    "state",
    "reason",
    "lesson",
    "controller",
    "changed_settings",
    "sim_time_s",
    "rtf",
    "e_ee_m",
    "e_ee_max_5s_m",
    "f_error_n",
    "score",
    "best_score",
    "idle_s",
    "connected_s",
)


def _cell(value: float | None) -> str:
    return "" if value is None else f"{value:.6g}"


def class_csv(rows: Iterable[SeatRow]) -> bytes:
    """The class table as CSV, one line per seat (names and settings as text: a spreadsheet must not run them)."""
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(CSV_COLUMNS)
    for r in rows:
        texts = [r.name, r.reason, r.changed]
        safe = ["'" + t if t[:1] in ("=", "+", "-", "@", "\t", "\r") else t for t in texts]
        writer.writerow(
            [
                r.number,
                safe[0],
                r.state,
                safe[1],
                r.lesson,
                r.controller,
                safe[2],
                f"{r.t:.3f}",
                f"{r.rtf:.3f}",
                _cell(r.e_ee),
                _cell(r.e_ee_max),
                _cell(r.f_error),
                _cell(r.score),
                _cell(r.best_score),
                f"{r.idle:.1f}",
                f"{r.connected:.1f}",
            ]
        )
    return out.getvalue().encode()
