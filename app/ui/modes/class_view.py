"""The teacher's Class tab in lab mode: every seat at a glance, the spotlight, leading the room, the class table.

Built in the unlocked teacher's own panel only (viser's per-client GUI: no other browser is sent a
widget of it, and each callback checks that the teacher's browser sent it). `ClassWatch`, one
thread, samples every seat's snapshot SAMPLE_HZ times a second and refreshes each teacher's tab
about once a second; it reads snapshots and attributes only, so a seat that stalls or stops never
holds it up. Students' names are shown through `app.ui.literal` only.
"""

from __future__ import annotations

import contextlib
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import viser
import viser.uplot as up

from app.lesson import Lesson
from app.ui.modes.class_roll import (
    ClassRoll,
    SeatRecord,
    SeatRow,
    class_csv,
    pick_seats,
    read_row,
)
from app.ui.modes.class_seats import TOLD_SPOTLIGHT, RoomError, ask_all, lead_record, seat_file, unreadable_row
from app.ui.modes.class_table import CHART_RANGE, SORTS, chart_data, summary_markdown, table_markdown, zip_files
from app.ui.panel.links import link_query
from app.ui.view import palette
from app.ui.view.fast_writes import write_data
from app.ui.view.plots import WINDOW
from app.ui.widgets import set_value

#: The Class tab is refreshed every this many samples (SAMPLE_HZ / 3: ~1.3 Hz).
REFRESH_EVERY = 3
#: The teacher's panel is this wide once the Class tab opens [CSS px] (the table has 11 columns).
TEACHER_PANEL_WIDTH = 900
#: Longest message to the class [characters].
MESSAGE_MAX = 300
NO_SPOTLIGHT = "(your own run)"
_COLORS: tuple[str, ...] = (palette.BLUE, palette.VERMILLION, palette.BLUISH_GREEN, palette.ORANGE)
_COLORS += (palette.REDDISH_PURPLE, palette.SKY_BLUE, palette.BLACK, palette.GREY)


def _missing(ports: Sequence[int]) -> str:
    """What a download leaves out: the seats of the lab processes that did not answer."""
    return f"; NOT included: the seats of the lab process(es) at port {', '.join(map(str, ports))}" if ports else ""


class ClassView:
    """The Class tab of the unlocked teacher's panel (`seat`, on `session`, in `client`'s page)."""

    def __init__(
        self,
        client: viser.ClientHandle,
        seat: Any,
        session: Any,
        roll: ClassRoll,
        lessons: Sequence[Lesson],
        waiting: Callable[[], int],
        rooms: Callable[[], list[Any]] = list,
    ) -> None:
        self.client, self.seat, self.session, self.roll = client, seat, session, roll
        self.lessons = list(lessons)
        self._waiting = waiting
        #: The other lab processes' rooms (app.ui.hall.room.RemoteRoom), none for a lab on one process
        self._rooms = rooms
        self._where: dict[int, Any] = {}  #: seat number -> the remote room it is in (as last refreshed)
        self.silent: list[int] = []  #: web ports of the lab processes that did not answer at the last refresh
        self.refused = 0  #: callbacks from another browser, ignored (forged messages)
        self.refreshes = 0  #: times the tab was refreshed (tests)
        self.unreadable = 0  #: seat readings that failed (shown as such)
        self.closed = False
        #: (seat, its notification), or (seat number, (its room, its RemoteSpot)) for another process's seat
        self._spotlit: tuple[Any, Any] | None = None
        gui = client.gui
        gui.main_panel.set_width(TEACHER_PANEL_WIDTH)
        self.tab = seat.panels.tabs.add_tab("Class", viser.Icon.USERS)
        with self.tab:
            self.summary = gui.add_markdown("**Class view** · starting…")
            self._chart_key = tuple(r.number for r in roll.connected())
            self.chart = self._add_chart(self._chart_key)
            self.sort = gui.add_dropdown("sort by", tuple(SORTS), initial_value="seat")
            self.table = gui.add_markdown("")
            with gui.add_folder("Lead the room"):
                self.to = gui.add_text("to seats", "all", hint="all (every student), or seat numbers: 1, 3, 5")
                labels = [f"{lesson.number}. {lesson.title}" for lesson in self.lessons] or ["(no lessons)"]
                self.lesson = gui.add_dropdown("lesson to send", labels, initial_value=labels[0])
                self.send_lesson = gui.add_button("Send lesson", icon=viser.Icon.SEND)
                hint = "Your lesson and settings, as your Copy link carries them"
                self.send_settings = gui.add_button("Send my settings", icon=viser.Icon.LINK, hint=hint)
                self.pause = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
                self.resume = gui.add_button("Resume", icon=viser.Icon.PLAYER_PLAY)
                self.reset = gui.add_button("Reset", icon=viser.Icon.REFRESH)
                self.message = gui.add_text("message", "", hint="Shown to every student as a notification")
                self.send_message = gui.add_button("Send message", icon=viser.Icon.MESSAGE)
            self.spotlight = gui.add_dropdown(
                "spotlight", (NO_SPOTLIGHT,), initial_value=NO_SPOTLIGHT, hint="Your 3D view and charts show this seat"
            )
            self.download_table = gui.add_button("Download class table", icon=viser.Icon.TABLE)
            self.download_runs = gui.add_button("Download every run", icon=viser.Icon.FILE_ZIP)
        self.send_lesson.on_click(self._mine(self._send_lesson))
        self.send_settings.on_click(self._mine(self._send_settings))
        self.pause.on_click(self._mine(lambda: self._each("pause")))
        self.resume.on_click(self._mine(lambda: self._each("resume")))
        self.reset.on_click(self._mine(lambda: self._each("reset")))
        self.send_message.on_click(self._mine(self._send_message))
        self.spotlight.on_update(self._mine(self._spotlight))
        self.sort.on_update(self._mine(lambda: self.refresh()))
        self.download_table.on_click(self._mine(self._download_table))
        self.download_runs.on_click(self._mine(self._download_runs))
        self._spot_labels: dict[str, int] = {}

    # -- who may ----------------------------------------------------------------------------------
    def _mine(self, action: Callable[[], object]) -> Callable[[Any], None]:
        """A callback that runs `action` only for the teacher's own browser (a forged message changes nothing)."""

        def callback(event: Any) -> None:
            client = getattr(event, "client", None)
            if self.closed or client is None or client.client_id != self.client.client_id:
                self.refused += 1
                return
            try:
                action()
            except Exception as exc:  # one failed action must not take the server down
                traceback.print_exc()
                self.seat.notify(f"class view: {exc!r}")

        return callback

    def _chosen(self, everyone: bool = False) -> tuple[list[SeatRecord], dict[Any, list[int]]]:
        """The seats the 'to seats' box names ('all': every student, the teacher's own seat aside):
        this process's records, and the numbers in each other process's room."""
        records = [r for r in self.roll.connected() if r.session is not None]
        numbers = [r.number for r in records] + list(self._where)
        text = "all" if everyone else self.to.value
        everyone = not str(text).strip() or "all" in str(text).lower().split()
        picked = set(pick_seats(text, numbers))
        local = [r for r in records if r.number in picked and not (everyone and r.session is self.session)]
        remote: dict[Any, list[int]] = {}
        for number, room in self._where.items():
            if number in picked:
                remote.setdefault(room, []).append(number)
        return local, remote

    def _each(self, kind: str, arg: str = "") -> int:
        """A Class-tab action on every chosen seat, wherever it runs, as if its student had done it
        (a message: to every student)."""
        local, remote = self._chosen(everyone=kind == "message")
        for r in local:
            lead_record(r, kind, arg)
        done, missed = len(local), 0
        for room, numbers in remote.items():
            try:
                done += room.lead(kind, arg, numbers)
            except RoomError:
                missed += len(numbers)
        if kind == "message":
            note = f"message sent to {done} student{'s' if done != 1 else ''}"
        else:
            note = f"done on {done} seat{'s' if done != 1 else ''}"
        if missed:
            note += f"; {missed} in a lab process that did not answer in time (it may or may not have been done)"
        self.seat.notify(note, warning=bool(missed))
        return done

    # -- leading the room -------------------------------------------------------------------------
    def _send_lesson(self) -> None:
        label = self.lesson.value
        lesson = next((le for le in self.lessons if f"{le.number}. {le.title}" == label), None)
        if lesson is None:
            return
        self._each("lesson", lesson.slug)

    def _send_settings(self) -> None:
        """The teacher's lesson and settings, opened on each chosen seat as the teacher's link would."""
        c = self.session.commands
        lesson = c.lesson
        base = lesson.scenario if lesson is not None else c.start
        query = link_query(c.scenario, str(lesson.number) if lesson is not None else None, base, c.choices)
        if not query:
            self.seat.notify("your settings are the server's start settings: nothing to send", warning=False)
            return
        self._each("settings", query)

    def _send_message(self) -> None:
        text = " ".join(str(self.message.value).split())[:MESSAGE_MAX]
        if text:
            self._each("message", text)

    def _spotlight(self) -> None:
        number = self._spot_labels.get(str(self.spotlight.value))
        record = next((r for r in self.roll.connected() if r.number == number), None)
        room = self._where.get(number) if number is not None and record is None else None
        if room is not None and number is not None:
            self.spot_remote(room, number)
        else:
            self.spot(record)

    def spot(self, record: SeatRecord | None) -> None:
        """Show `record`'s run in the teacher's scene and charts (None: the teacher's own); its student is told."""
        self._unspot()
        if record is None or record.session is None or record.session is self.session:
            return
        self.session.spotlight = record.session
        client = getattr(record.seat, "client", None)
        note = client.add_notification("Spotlight", TOLD_SPOTLIGHT, with_close_button=True) if client else None
        self._spotlit = (record, note)

    def spot_remote(self, room: Any, number: int) -> None:
        """Show seat `number` of another lab process (its frames fetched from there); its student is told there."""
        self._unspot()
        try:
            spot = room.spot(number, WINDOW)
        except RoomError as exc:
            self.seat.notify(f"spotlight: {exc}")
            return
        try:
            room.tell(number, True)
        except RoomError as exc:
            spot.close()
            self.seat.notify(f"spotlight: {exc}")
            return
        self.session.spotlight = spot
        self._spotlit = (number, (room, spot))

    def _unspot(self) -> None:
        """The spotlight goes back to the teacher's own run; the student shown is told."""
        spotlit, self._spotlit = self._spotlit, None
        self.session.spotlight = None
        if spotlit is None:
            return
        shown, note = spotlit
        if isinstance(shown, int):
            room, spot = note
            spot.close()
            with contextlib.suppress(RoomError):
                room.tell(shown, False)
        elif note is not None:
            note.remove()

    # -- collecting -------------------------------------------------------------------------------
    def _download_table(self) -> None:
        now = time.monotonic()
        rows = [self._row(r, now) for r in self.roll.ever()]
        got, missed = ask_all(self._rooms(), "ever", now)
        for more in got:
            rows += more
        rows.sort(key=lambda row: row.number)
        stamp = time.strftime("%Y%m%d-%H%M%S")
        self.client.send_file_download(f"mm-lab_class_{stamp}.csv", class_csv(rows), save_immediately=True)
        self.seat.notify(f"class table sent ({len(rows)} seats)" + _missing(missed), warning=bool(missed))

    def _download_runs(self) -> None:
        files = [seat_file(r) for r in self.roll.connected() if r.session is not None]
        got, missed = ask_all(self._rooms(), "runs")
        for more in got:
            files += more
        data = zip_files(sorted(files))
        stamp = time.strftime("%Y%m%d-%H%M%S")
        self.client.send_file_download(f"mm-lab_class_runs_{stamp}.zip", data, save_immediately=True)
        note = f"every run sent ({len(files)} recordings, {len(data) / 1e6:.1f} MB)" + _missing(missed)
        self.seat.notify(note, warning=bool(missed))

    # -- refreshing -------------------------------------------------------------------------------
    def _add_chart(self, numbers: tuple[int, ...], order: float | None = None) -> viser.GuiUplotHandle:
        series = [up.Series(label="s ago")]
        series += [up.Series(label=f"#{n}", stroke=_COLORS[i % len(_COLORS)], width=1.2) for i, n in enumerate(numbers)]
        if not numbers:  # uPlot needs one y series
            series.append(up.Series(label="–"))
        empty = np.zeros(2)
        # No legend: with a class it would be a wall of labels (30 seats); the table names the seats.
        return self.client.gui.add_uplot(
            data=(empty, *[np.full(2, np.nan) for _ in series[1:]]),
            series=tuple(series),
            title="‖e_ee‖ of every seat [mm], last 60 s (top edge: diverged)",
            scales={
                "x": up.Scale(time=False, auto=True),
                "y": up.Scale(auto=False, range=CHART_RANGE, distr=3, log=10),
            },
            axes=(up.Axis(label="s ago", size=30), up.Axis(size=50, ticks={"show": False})),
            legend=up.Legend(show=False),
            height=180,
            order=order,
        )

    def _row(self, record: SeatRecord, now: float) -> SeatRow:
        """A seat's row; one whose reading fails shows so (it never stops the others' rows)."""
        try:
            return read_row(record, now)
        except Exception as exc:
            self.unreadable += 1
            return unreadable_row(record, exc)

    def _remote(self, now: float) -> tuple[list[SeatRow], list[tuple[int, list[tuple[float, float]]]], int]:
        """The other processes' seats: rows, ‖e_ee‖ samples and waiting lines (a process that does not
        answer is skipped, and left alone a while: app.ui.hall.room.BACKOFF)."""
        rows: list[SeatRow] = []
        samples: list[tuple[int, list[tuple[float, float]]]] = []
        where: dict[int, Any] = {}
        silent, waiting = [], 0
        for room in self._rooms():
            try:
                got, history, queued = room.summary(now)
            except RoomError:
                silent.append(room.port)
                continue
            rows += got
            samples += history
            waiting += queued
            where.update({row.number: room for row in got})
        self._where, self.silent = where, silent
        return rows, samples, waiting

    def refresh(self, now: float | None = None) -> None:
        """Summary, table, chart and the spotlight's choices, from the seats' snapshots (in every lab process)."""
        if self.closed:
            return
        now = time.monotonic() if now is None else now
        records = [r for r in self.roll.connected() if r.session is not None]
        rows = [self._row(r, now) for r in records]
        far_rows, far_samples, far_waiting = self._remote(now)
        spotlit = self._spotlit
        far_ended = spotlit is not None and isinstance(spotlit[0], int) and spotlit[1][1].closed
        if spotlit is not None and (far_ended or (not isinstance(spotlit[0], int) and spotlit[0].left is not None)):
            self._unspot()
        if far_ended:  # the seat left or its process stopped answering: say so, and show the choice undone
            set_value(self.spotlight, NO_SPOTLIGHT)
            self.seat.notify("spotlight ended: that seat left, or its lab process stopped answering")
        own = {r.number for r in records if r.session is self.session}
        rows = sorted(rows + far_rows, key=lambda row: row.number)
        labels = {f"{r.number}. {r.name}"[:60]: r.number for r in rows if r.number not in own}
        samples = sorted([(r.number, list(r.samples)) for r in records] + far_samples)
        waiting = self._waiting() + far_waiting
        with self.client.atomic():
            summary = summary_markdown(rows, waiting)
            if self.silent:
                summary += (
                    f" · {len(self.silent)} lab process(es) not answering (ports {', '.join(map(str, self.silent))})"
                )
            self.summary.content = summary
            text = table_markdown(rows, str(self.sort.value))
            if self.table.content != text:
                self.table.content = text
            key = tuple(n for n, _ in samples)
            if key != self._chart_key:
                order = self.chart.order
                self.chart.remove()
                with self.tab:
                    self.chart = self._add_chart(key, order)
                self._chart_key = key
            write_data(self.chart, chart_data([history for _, history in samples], now))
            if labels != self._spot_labels:
                self._spot_labels = labels
                options = (NO_SPOTLIGHT, *labels)
                current = self.spotlight.value if self.spotlight.value in options else NO_SPOTLIGHT
                self.spotlight.options = options
                set_value(self.spotlight, current)
        self.refreshes += 1

    def close(self) -> None:
        """The teacher's browser left: the spotlight goes, nothing is refreshed any more."""
        self.closed = True
        self._unspot()
