"""A lab process's room as the teacher's class view uses it, here (`LocalRoom`) or in another process.

`LocalRoom` is what a lab process answers about its own seats, for the other processes' class views
(app.ui.hall.peers): the seats' rows and ‖e_ee‖ samples, leading them (the Class tab's buttons), the
spotlight's frames and the runs' files. `RemoteRoom` asks another process the same over a
`PeerLink`; `RemoteSpot` is a seat of another process as the teacher's own scene and charts show it.
Everything that crosses is data: rows, numbers, strings, snapshots and arrays.
"""

from __future__ import annotations

import contextlib
import threading
import time
import traceback
from collections.abc import Sequence
from typing import Any

import numpy as np

from app.ui.hall.peers import CALL_TIMEOUT, PeerError, PeerLink
from app.ui.modes.class_roll import SeatRecord, SeatRow, read_row
from app.ui.modes.class_seats import LEAD_KINDS, TOLD_SPOTLIGHT, lead_record, seat_file, seat_frame, unreadable_row
from app.ui.run.snapshot import Snapshot

#: The spotlight's frames per second; its rows come with every SPOT_ROWS_EVERY-th frame; it ends
#: after SPOT_MISSES frames in a row that did not come.
SPOT_HZ, SPOT_ROWS_EVERY, SPOT_MISSES = 20.0, 6, 10
#: Seconds a process that did not answer is left alone; a Class-tab action's limit (30 seats relaunched).
BACKOFF, LEAD_TIMEOUT = 5.0, 30.0


class LocalRoom:
    """This process's seats, as the other processes' class views ask for them (`mode`: its LabMode)."""

    def __init__(self, mode: Any) -> None:
        self.mode = mode
        self._notes: dict[int, Any] = {}  #: seat number -> the spotlight notification shown there
        self._notes_lock = threading.Lock()  #: the desk answers from a thread per connected process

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

    def summary(self, now: float) -> tuple[list[SeatRow], list[tuple[int, list[tuple[float, float]]]], int]:
        """What a class view refreshes from, in one request: rows, ‖e_ee‖ samples, the waiting line."""
        return self.rows(now), self.samples(), self.waiting()

    def ever(self, now: float) -> list[SeatRow]:
        """Every seat's row, left ones too (the class table's download; one that cannot be read says so)."""
        out = []
        for r in self.mode.roll.ever():
            try:
                out.append(read_row(r, now))
            except Exception as exc:
                out.append(unreadable_row(r, exc))
        return out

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
        record = self._seat(number)
        client = getattr(getattr(record, "seat", None), "client", None)
        with self._notes_lock:
            note = self._notes.pop(number, None)
            live = {r.number for r in self._connected()}
            for gone in [n for n in self._notes if n not in live]:  # seats that left meanwhile
                del self._notes[gone]
            if on and client is not None:
                self._notes[number] = client.add_notification("Spotlight", TOLD_SPOTLIGHT, with_close_button=True)
        if note is not None:
            with contextlib.suppress(Exception):  # its page may have gone
                note.remove()
        return record is not None

    def frame(
        self, number: int, seconds: float | None, since: tuple[int, float] | None = None
    ) -> tuple[Snapshot, Any, Any, bool] | None:
        """The spotlight's frame of a seat (None: not here any more); `since`: see `seat_frame`."""
        record = self._seat(number)
        return None if record is None else seat_frame(record, seconds, since)

    def runs(self, numbers: Sequence[int] | None = None) -> list[tuple[str, bytes]]:
        """The connected seats' recordings (these numbers only, if given; one that cannot be read is left out)."""
        out = []
        for r in self._connected():
            if numbers is None or r.number in numbers:
                try:
                    out.append(seat_file(r))
                except Exception:
                    traceback.print_exc()
        return out


class RemoteRoom:
    """Another lab process's seats, asked over its desk; every call may raise PeerError.

    Three lines to it, so that a long request never holds a short one up: the door's seat counts,
    the class view's refreshes and spotlight notices, and the teacher's actions and downloads (a
    spotlight opens its own). Once it failed to answer, it is not asked again for BACKOFF seconds.
    """

    def __init__(self, address: tuple[str, int], key: bytes, port: int) -> None:
        self.address, self._key = address, key
        self.port = port  #: its web port (what the teacher is told when it does not answer)
        self.counts, self.quick, self.bulk = (PeerLink(address, key) for _ in range(3))
        self._silent_until = 0.0

    def _ask(self, link: PeerLink, operation: str, *args: Any, timeout: float, wait: float | None = None) -> Any:
        if time.monotonic() < self._silent_until:
            raise PeerError(f"lab process at port {self.port} is not answering")
        try:
            return link.call(operation, *args, timeout=timeout, wait=wait)
        except PeerError:
            self._silent_until = time.monotonic() + BACKOFF
            raise

    def seats(self) -> int:
        return int(self.counts.call("seats", timeout=1.0))

    def summary(self, now: float) -> tuple[list[SeatRow], list[tuple[int, list[tuple[float, float]]]], int]:
        # a refresh already asking (another teacher's, or a sort change): this one skips, it does not queue
        rows, samples, waiting = self._ask(self.quick, "summary", now, timeout=CALL_TIMEOUT, wait=0.2)
        return list(rows), list(samples), int(waiting)

    def tell(self, number: int, on: bool) -> bool:
        return bool(self._ask(self.quick, "tell", number, on, timeout=CALL_TIMEOUT))

    def lead(self, kind: str, arg: str, numbers: Sequence[int]) -> int:
        return int(self._ask(self.bulk, "lead", kind, arg, list(numbers), timeout=LEAD_TIMEOUT))

    def ever(self, now: float) -> list[SeatRow]:
        return list(self._ask(self.bulk, "ever", now, timeout=10.0))

    def runs(self, numbers: Sequence[int] | None = None) -> list[tuple[str, bytes]]:
        return list(self._ask(self.bulk, "runs", None if numbers is None else list(numbers), timeout=60.0))

    def spot(self, number: int, seconds: float) -> RemoteSpot:
        """Seat `number` as the teacher's spotlight shows it (its frames fetched from its process)."""
        return RemoteSpot(PeerLink(self.address, self._key), number, seconds)

    def close(self) -> None:
        """Hang up every line."""
        for link in (self.counts, self.quick, self.bulk):
            link.close()


class _Frame:
    """The spotlight's view of a remote seat for one render: the snapshot and the rows it came with."""

    def __init__(self, snap: Snapshot, rows: np.ndarray, twin_rows: np.ndarray | None) -> None:
        self.snap, self._rows, self._twin_rows = snap, rows, twin_rows
        self.held = None

    def windows(self, seconds: float) -> tuple[np.ndarray, np.ndarray | None]:
        return self._rows, self._twin_rows


def _last_seconds(rows: np.ndarray, seconds: float) -> np.ndarray:
    """The rows of the last `seconds` of simulated time (as `Recorder.window` cuts them)."""
    if not rows.shape[0]:
        return rows
    t = rows[:, 0]
    return rows[int(np.searchsorted(t, t[-1] - seconds)) :]


class RemoteSpot:
    """A seat of another process in the teacher's scene and charts (what `Session.render` reads of a session).

    One thread fetches its snapshot SPOT_HZ times a second and its rows every SPOT_ROWS_EVERY-th
    frame; `closed` once the seat is gone or its process stops answering (the view falls back to
    the teacher's own run).
    """

    def __init__(self, link: PeerLink, number: int, seconds: float) -> None:
        self.link, self.number, self.seconds = link, number, seconds
        first = self._fetch(seconds, None)
        if first is None:
            link.close()
            raise PeerError(f"seat {number} is not in that lab process any more")
        snap, rows, twin_rows, _ = first
        self._latest = _Frame(snap, rows, twin_rows)
        self.tails = 0  #: row fetches answered with only the rows after those held (tests)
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
        self.link.close()

    def _fetch(self, seconds: float | None, since: tuple[int, float] | None) -> tuple[Snapshot, Any, Any, bool] | None:
        return self.link.call("frame", self.number, seconds, since, timeout=1.0)  # type: ignore[no-any-return]

    def _since(self) -> tuple[int, float] | None:
        """(generation, t) of the newest row held: what a tail must continue."""
        last = self._latest
        rows = last._rows
        return None if rows is None or not rows.shape[0] else (last.snap.generation, float(rows[-1, 0]))

    def _merged(self, snap: Snapshot, rows: Any, twin_rows: Any, tail: bool) -> _Frame:
        """The frame to draw: a whole window as it came, or a tail after the rows held (kept to `seconds`)."""
        last = self._latest
        if not tail:
            return _Frame(snap, rows, twin_rows)
        self.tails += 1
        twin = twin_rows
        if snap.twin is not None and last._twin_rows is not None and twin_rows is not None:
            twin = _last_seconds(np.concatenate([last._twin_rows, twin_rows]), self.seconds)
        return _Frame(snap, _last_seconds(np.concatenate([last._rows, rows]), self.seconds), twin)

    def _run(self) -> None:
        k = misses = 0
        while not self._stop.wait(1.0 / SPOT_HZ):
            k += 1
            with_rows = k % SPOT_ROWS_EVERY == 0
            try:
                got = self._fetch(self.seconds, self._since()) if with_rows else self._fetch(None, None)
            except PeerError:
                misses += 1
                if misses < SPOT_MISSES:  # a busy moment of its process: keep the last frame
                    continue
                got = None
            if got is None:  # the seat left, or its process stopped answering
                self.close()
                return
            misses = 0
            snap, rows, twin_rows, tail = got
            if with_rows:
                self._latest = self._merged(snap, rows, twin_rows, tail)
            else:
                last = self._latest
                self._latest = _Frame(snap, last._rows, last._twin_rows)
