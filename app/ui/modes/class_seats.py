"""What the teacher's class view does to one seat, and asks of a room of seats (here or in another process).

The Class tab reads and leads this process's seats directly and the other lab processes' through
their rooms (app.ui.hall.room), which answer with the same helpers: a seat's row, an action on it
(`lead_record`), what the spotlight draws of it (`seat_frame`) and its recording (`seat_file`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from app.errors import MMLabError
from app.ui.modes.class_roll import SeatRecord, SeatRow
from app.ui.panel import export
from app.ui.run.snapshot import Snapshot

TOLD_SPOTLIGHT = "Your teacher is showing your run to the class (read only: nothing changes in your simulation)."
#: What the Class tab's buttons do to a seat: kind -> (its argument) -> done on the seat.
LEAD_KINDS = ("pause", "resume", "reset", "lesson", "settings", "message")


class RoomError(MMLabError):
    """A room of seats in another lab process did not answer."""


def unreadable_row(record: SeatRecord, exc: BaseException) -> SeatRow:
    """The row of a seat whose reading failed: shown as such (it never stops the others' rows)."""
    t = record.last.t if record.last is not None else 0.0
    reason = f"could not be read ({type(exc).__name__})"
    return SeatRow(record.number, record.label, "", "", "", "not advancing", reason, t, 0, 0, 0, 0, None, None, 0, 0)


def lead_record(record: SeatRecord, kind: str, arg: str) -> None:
    """One Class-tab action on one seat, as if its student had done it (a refused one gets a notice there)."""
    session, seat = record.session, record.seat
    if kind == "message":
        client = getattr(seat, "client", None)
        if client is not None:
            client.add_notification("From your teacher", arg, with_close_button=True, color="blue")
        return
    actions = {
        "pause": lambda: session.commands.set_paused(True),
        "resume": lambda: session.commands.set_paused(False),
        "reset": lambda: session.commands.reset(),
        "lesson": lambda: seat.lessons.choose(arg),
        "settings": lambda: seat.links.apply(arg),
    }
    session.commands.guard(actions[kind])()


def seat_frame(
    record: SeatRecord, seconds: float | None, since: tuple[int, float] | None = None
) -> tuple[Snapshot, np.ndarray | None, np.ndarray | None, bool]:
    """What the spotlight draws of a seat: its snapshot (no recorders in it) and, if asked, its rows' window.

    `since` = (generation, t) of the newest row the asker holds: when this window continues it (same
    run, at the present, that row still in it), only the rows after t come, and the last item is True
    (a tail); otherwise the whole window (False): 0.3 s of rows a fetch (30 rows, 13 kB), not 20 s (0.85 MB).
    """
    session = record.session
    view = session.commands.timeline.view(session.runner.current())
    rows, twin_rows = view.windows(seconds) if seconds else (None, None)
    snap = view.snap
    tail = rows is not None and since is not None and since[0] == snap.generation and view.held is None
    if tail:
        assert rows is not None and since is not None
        k = int(np.searchsorted(rows[:, 0], since[1], side="right"))
        tail = k > 0 and abs(float(rows[k - 1, 0]) - since[1]) < 1e-9
        if tail:
            rows = rows[k:]
            if twin_rows is not None and snap.twin is not None:  # a twin runs in lockstep: its rows too
                twin_rows = twin_rows[twin_rows[:, 0] > since[1]]
    twin = snap.twin
    if twin is not None:  # its recorder stays here: the twin's rows travel with the frame
        twin = dataclasses.replace(twin, recorder=None)  # type: ignore[arg-type]
    return dataclasses.replace(snap, twin=twin, replay=None), rows, twin_rows, tail


def seat_file(record: SeatRecord) -> tuple[str, bytes]:
    """A seat's recording as its Download CSV makes it, named by seat number."""
    session = record.session
    rec = export.live_recording(session.runner, session.commands.scenario)
    return f"seat{record.number:02d}_{export.file_stem(rec)}.csv", export.csv_bytes(rec)


def ask_all(rooms: Sequence[Any], operation: str, *args: Any) -> tuple[list[Any], list[int]]:
    """`operation` on every room: the answers of those that answered, and the web ports of those that did not."""
    answers, missed = [], []
    for room in rooms:
        try:
            answers.append(getattr(room, operation)(*args))
        except RoomError:
            missed.append(room.port)
    return answers, missed
