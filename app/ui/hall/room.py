"""A lab process's room as the teacher's class view uses it, here (`LocalRoom`) or in another process.

`LocalRoom` is what a lab process answers about its own seats, for the other processes' class views
(app.ui.hall.peers): the seats' rows and ‖e_ee‖ samples, leading them (the Class tab's buttons), the
spotlight's frames and the runs' files. `RemoteRoom` asks another process the same over a
`PeerLink`; `RemoteSpot` is a seat of another process as the teacher's own scene and charts show it.
Everything that crosses is data: rows, numbers, strings, snapshots and arrays.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from typing import Any

import numpy as np

from app.ui.hall.peers import PeerError, PeerLink
from app.ui.modes.class_roll import SeatRecord, SeatRow, read_row
from app.ui.modes.class_seats import LEAD_KINDS, TOLD_SPOTLIGHT, lead_record, seat_file, seat_frame, unreadable_row
from app.ui.run.snapshot import Snapshot

#: The spotlight's frames per second and the rows' window [s] (the charts' WINDOW).
SPOT_HZ, SPOT_ROWS_EVERY = 20.0, 6


class LocalRoom:
    """This process's seats, as the other processes' class views ask for them (`mode`: its LabMode)."""

    def __init__(self, mode: Any) -> None:
        self.mode = mode
        self._notes: dict[int, Any] = {}  #: seat number -> the spotlight notification shown there

    def _connected(self) -> list[SeatRecord]:
        return [r for r in self.mode.roll.connected() if r.session is not None]

    def _seat(self, number: int) -> SeatRecord | None:
        return next((r for r in self._connected() if r.number == number), None)

    def seats(self) -> int:
        """Browsers this process holds: seats, seats being built, and the waiting line."""
        return len(self.mode.sessions()) + self.mode.building + len(self.mode.line)

    def waiting(self) -> int:
        """Browsers in this process's waiting line."""
        return len(self.mode.line)

    def rows(self, now: float) -> list[SeatRow]:
        """The connected seats' rows."""
        out = []
        for r in self._connected():
            try:
                out.append(read_row(r, now))
            except Exception as exc:
                out.append(unreadable_row(r, exc))
        return out

    def ever(self, now: float) -> list[SeatRow]:
        """Every seat's row, left ones too (the class table's download)."""
        return [read_row(r, now) for r in self.mode.roll.ever()]

    def samples(self) -> list[tuple[int, list[tuple[float, float]]]]:
        """(number, its ‖e_ee‖ samples) of each connected seat (time.monotonic(): the same clock in every process)."""
        return [(r.number, list(r.samples)) for r in self._connected()]

    def lead(self, kind: str, arg: str, numbers: Sequence[int]) -> int:
        """A Class-tab action on these seats; how many it was done on."""
        if kind not in LEAD_KINDS:
            raise ValueError(f"not a class action: {kind!r}")
        chosen = set(numbers)
        done = 0
        for r in self._connected():
            if r.number in chosen:
                lead_record(r, kind, str(arg))
                done += 1
        return done

    def tell(self, number: int, on: bool) -> bool:
        """Tell a seat's student the teacher shows their run (on) or no longer does; whether it is here."""
        note = self._notes.pop(number, None)
        if note is not None:
            note.remove()
        record = self._seat(number)
        client = getattr(getattr(record, "seat", None), "client", None)
        if on and client is not None:
            self._notes[number] = client.add_notification("Spotlight", TOLD_SPOTLIGHT, with_close_button=True)
        return record is not None

    def frame(self, number: int, seconds: float | None) -> tuple[Snapshot, Any, Any] | None:
        """The spotlight's frame of a seat (None: not here any more)."""
        record = self._seat(number)
        return None if record is None else seat_frame(record, seconds)

    def runs(self, numbers: Sequence[int] | None = None) -> list[tuple[str, bytes]]:
        """The connected seats' recordings (these numbers only, if given)."""
        return [seat_file(r) for r in self._connected() if numbers is None or r.number in numbers]


class RemoteRoom:
    """Another lab process's seats, asked over its desk; every call may raise PeerError."""

    def __init__(self, link: PeerLink, port: int) -> None:
        self.link = link
        self.port = port  #: its web port (what the teacher is told when it does not answer)

    def seats(self) -> int:
        return int(self.link.call("seats", timeout=1.0))

    def waiting(self) -> int:
        return int(self.link.call("waiting"))

    def rows(self, now: float) -> list[SeatRow]:
        return list(self.link.call("rows", now))

    def ever(self, now: float) -> list[SeatRow]:
        return list(self.link.call("ever", now))

    def samples(self) -> list[tuple[int, list[tuple[float, float]]]]:
        return list(self.link.call("samples"))

    def lead(self, kind: str, arg: str, numbers: Sequence[int]) -> int:
        return int(self.link.call("lead", kind, arg, list(numbers)))

    def tell(self, number: int, on: bool) -> bool:
        return bool(self.link.call("tell", number, on))

    def frame(self, number: int, seconds: float | None) -> tuple[Snapshot, Any, Any] | None:
        return self.link.call("frame", number, seconds)  # type: ignore[no-any-return]

    def runs(self, numbers: Sequence[int] | None = None) -> list[tuple[str, bytes]]:
        return list(self.link.call("runs", None if numbers is None else list(numbers), timeout=60.0))

    def spot(self, number: int, seconds: float) -> RemoteSpot:
        """Seat `number` as the teacher's spotlight shows it (its frames fetched from its process)."""
        return RemoteSpot(self, number, seconds)


class _Frame:
    """The spotlight's view of a remote seat for one render: the snapshot and the rows it came with."""

    def __init__(self, snap: Snapshot, rows: np.ndarray, twin_rows: np.ndarray | None) -> None:
        self.snap, self._rows, self._twin_rows = snap, rows, twin_rows
        self.held = None

    def windows(self, seconds: float) -> tuple[np.ndarray, np.ndarray | None]:
        return self._rows, self._twin_rows


class RemoteSpot:
    """A seat of another process in the teacher's scene and charts (what `Session.render` reads of a session).

    One thread fetches its snapshot SPOT_HZ times a second and its rows every SPOT_ROWS_EVERY-th
    frame; `closed` once the seat is gone or its process stops answering (the view falls back to
    the teacher's own run).
    """

    def __init__(self, room: RemoteRoom, number: int, seconds: float) -> None:
        self.room, self.number, self.seconds = room, number, seconds
        first = room.frame(number, seconds)
        if first is None:
            raise PeerError(f"seat {number} is not in that lab process any more")
        snap, rows, twin_rows = first
        self._latest = _Frame(snap, rows, twin_rows)
        self._stop = threading.Event()
        self.runner, self.commands = self, self  # Session.render: shown.runner.current(), shown.commands.timeline
        self.timeline = self
        self._thread = threading.Thread(target=self._run, name="mm-lab-spot", daemon=True)
        self._thread.start()

    @property
    def closed(self) -> bool:
        return self._stop.is_set()

    def current(self) -> Snapshot:
        return self._latest.snap

    def view(self, snap: Snapshot) -> _Frame:
        return self._latest

    def close(self) -> None:
        self._stop.set()

    def _run(self) -> None:
        k = 0
        while not self._stop.wait(1.0 / SPOT_HZ):
            k += 1
            with_rows = k % SPOT_ROWS_EVERY == 0
            try:
                got = self.room.frame(self.number, self.seconds if with_rows else None)
            except PeerError:
                got = None
            if got is None:
                self._stop.set()
                return
            snap, rows, twin_rows = got
            last = self._latest
            self._latest = _Frame(snap, rows if with_rows else last._rows, twin_rows if with_rows else last._twin_rows)
