"""A seat: one control panel (status line, tabs, lessons, downloads) on one session's simulation.

Open mode has one seat in the server's GUI (every browser shares its widgets); presenter mode gives
each browser its own seat on the shared simulation, locked until the teacher types the passcode;
lab mode gives each browser its own seat on its own simulation. A seat re-reads the settings when
another seat changed them (`sync`, driven by the render loop), and writes its status line. It
reaches the simulation through the session's `Commands` only, and the session reaches it through
`app.ui.session.SeatView` only.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import viser

from app.lesson import Lesson
from app.ui.page.page_script import KEY_HELP, PageChannel
from app.ui.panel import export
from app.ui.panel.chart_export import chart_download
from app.ui.panel.keys import HelpOverlay, KeyHandler, seat_keys
from app.ui.panel.lock import PASSCODE_MAX, PasscodeLock
from app.ui.panel.panels import Gate, Panels, build_panels, set_value
from app.ui.panel.status import status_markdown
from app.ui.run.commands import Commands
from app.ui.run.fair_share import EXPORT, INPUT, LINK, Allowance
from app.ui.run.snapshot import Snapshot

#: A seat is not re-synced while its own user changed something this recently [s] (no tug of war
#: between a slider being dragged and the settings it has just sent).
SYNC_HOLD = 1.0
#: How long a seat's own notice stays on its status line [s].
SEAT_NOTICE_SECONDS = 8.0

LOCKED_BANNER = (
    "**Watching the teacher's simulation.** The settings are locked; the 3D view (drag to orbit, "
    "scroll to zoom), the plots and the downloads are yours."
)
UNLOCKED_BANNER = "**You have the controls.** Everyone watching sees your changes; *Lock again* hands them back."
LAB_BANNER = (
    "**Your own simulation.** Nobody else sees or changes it; reload this tab within 5 minutes and it "
    "comes back, close the tab and it ends."
)


class LockBox:
    """The 'Teacher' folder of a presenter-mode seat: passcode field, Unlock and Lock buttons."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.banner = gui.add_markdown(LOCKED_BANNER)
        self.folder = gui.add_folder("Teacher: unlock the controls", expand_by_default=False)
        with self.folder:
            self.passcode = gui.add_text("passcode", "", hint="Printed in the terminal that runs mm-lab serve")
            self.unlock = gui.add_button("Unlock", icon=viser.Icon.LOCK_OPEN)
            self.lock = gui.add_button("Lock again", icon=viser.Icon.LOCK, visible=False)


def tell_browser(client: Any, allowance: Allowance) -> None:
    """A notification in that browser only: some of its input was refused (app.ui.run.fair_share)."""
    if hasattr(client, "add_notification"):
        client.add_notification(
            "Too much at once", allowance.refusal, with_close_button=True, auto_close_seconds=8.0, color="yellow"
        )


class Seat:
    """One control panel on a session's `commands`; `client` is None for the server's shared panel."""

    def __init__(
        self,
        gui: viser.GuiApi,
        commands: Commands,
        lessons: Sequence[Lesson],
        *,
        client: viser.ClientHandle | None = None,
        passcode: PasscodeLock | None = None,
        banner: str | None = None,
        on_lock_change: Callable[[Seat, bool], None] | None = None,
    ) -> None:
        self.commands = commands
        self.client = client
        self.locked = passcode is not None
        self._passcode = passcode
        self._on_lock_change = on_lock_change
        self.touched = 0.0  #: time.monotonic() of this seat's last accepted change
        self._shown = self.commands.version
        self._notice: tuple[str, bool, float] | None = None
        self._exporting = threading.Lock()
        self.closed = False
        self.box = LockBox(gui) if passcode is not None else None
        #: The banner above the panel (lab mode puts the name box under it), or None.
        self.banner = gui.add_markdown(banner) if banner is not None else None
        gate = Gate(self._allowed, self._refused)
        self.panels: Panels = build_panels(gui, commands, gate, lessons, notify=self.notify, after=self.show_settings)
        p = self.panels
        #: The panel's parts a seat drives: the lessons and the reader, the timeline, the replay box
        #: (a live session's panel has none), the link desk, the chart download (app.ui.panel.run_tab).
        self.lessons, self.reading, self.timeline, self.replay = p.lessons, p.reading, p.timeline, p.replay
        self.links, self.charts = p.links, p.charts
        #: Keyboard: token (app.ui.page.page_script.KEYS) -> handler; a feature adds one with one line,
        #: `seat.keys["p"] = handler` (wrap it in the gate if it changes the run: app.ui.panel.keys).
        self.keys: dict[str, KeyHandler] = seat_keys(self.commands, p)
        self.help = HelpOverlay(KEY_HELP)
        self.keys["help"], self.keys["escape"] = self.help.toggle, self.help.close
        p.present.on_click(lambda event: self._on_key("p", event.client))
        p.shortcuts.on_click(lambda event: self._on_key("help", event.client))
        #: Also told the page's address (after `links` applied its link) once per page load; None: nobody.
        self.on_url: Callable[[str, Any], None] | None = None
        #: Told the seat token each page load reports ('' when the tab had none; app.ui.page.seat_token); None: nobody.
        self.on_seat: Callable[[str, Any], None] | None = None
        #: This seat took over a reloaded page's run: the page's link is not applied to it again.
        self.resumed = False
        #: Each browser's page size [CSS px] as its script reports it; `on_size` hears every report.
        self.page_sizes: dict[int, tuple[int, int]] = {}
        self.on_size: Callable[[int, int, Any], None] | None = None
        self.page = self.page_channel(gui)
        self.panels.trails.on_update(self._on_trails)
        self.panels.download_csv.on_click(lambda event: self._download(event, "csv"))
        self.panels.download_png.on_click(lambda event: self._download(event, "png"))
        self.panels.download_page.on_click(lambda event: self._download(event, "html"))
        self.charts.on_download(self._download_chart)
        if self.box is not None:
            self.box.unlock.on_click(self._unlock)
            self.box.lock.on_click(lambda _: self.set_locked(True))
        self.panels.set_locked(self.locked)
        if client is None:  # open mode's shared panel: its status line is everyone's
            commands.shares.on_refused = tell_browser
        self.sync(force=True)

    # -- keys and the page's URL ------------------------------------------------------------------
    def _afford(self, client: Any, allowance: Allowance, cost: float = 1.0) -> bool:
        """Whether this browser may have this input now; if not, it is told why (app.ui.run.fair_share)."""
        if self.commands.shares.spend(client, allowance, cost):
            return True
        self.notify(allowance.refusal)
        return False

    def _on_key(self, token: str, client: Any) -> None:
        handler = self.keys.get(token)
        if handler is not None and not self.closed and self._afford(client, INPUT):
            handler(client)

    def _on_page_size(self, width: int, height: int, client: Any) -> None:
        if client is None or self.closed:
            return
        self.page_sizes[client.client_id] = (width, height)
        if self.on_size is not None:
            self.on_size(width, height, client)

    def page_channel(self, gui: viser.GuiApi) -> PageChannel:
        """This seat's page channel in a panel of `gui`; presentation mode adds a second one (the keys
        still work while this seat's panel is minimized: a minimized panel's widgets leave the page)."""
        return PageChannel(
            gui,
            self._on_key,
            self._on_page_url,
            on_copy=self.links.copied,
            on_size=self._on_page_size,
            on_seat=self._on_seat,
        )

    def _on_seat(self, token: str, client: Any) -> None:
        if not self.closed and self.on_seat is not None:
            self.on_seat(token, client)

    def page_size(self, client_id: int) -> tuple[int, int] | None:
        """The last size [CSS px] this browser's page reported, or None."""
        return self.page_sizes.get(client_id)

    def _on_page_url(self, href: str, client: Any) -> None:
        if self.closed or not self._afford(client, LINK):
            return
        if self.resumed:  # the run came back with its settings: the link was applied when the page first opened
            self.links.page_reported(href.split("?", 1)[0].split("#", 1)[0], client, locked=self.locked)
            return
        self.links.page_reported(href, client, locked=self.locked)
        if self.on_url is not None:
            self.on_url(href, client)

    # -- the lock --------------------------------------------------------------------------------
    def _allowed(self) -> bool:
        if self.locked or self.closed:
            return False
        self.touched = time.monotonic()
        return True

    def _refused(self) -> None:
        self.notify("the settings are locked: the teacher drives this simulation")
        self.sync(force=True)  # put back what a forged message may have moved

    def _unlock(self, _: Any) -> None:
        if self.box is None or self._passcode is None or not self.locked:
            return
        typed = self.box.passcode.value
        set_value(self.box.passcode, "")  # never leave the passcode on screen
        cid = self.client.client_id if self.client is not None else -1
        typed = typed[: PASSCODE_MAX + 1] if isinstance(typed, str) else ""
        attempt = self._passcode.attempt(cid, typed)
        self.notify(attempt.message, warning=not attempt.granted)
        if attempt.granted:
            self.set_locked(False)

    def set_locked(self, locked: bool) -> None:
        """Lock (viewer) or unlock (teacher) this seat's settings."""
        if self.box is None or locked == self.locked:
            return
        self.locked = locked
        self.panels.set_locked(locked)
        self.box.banner.content = LOCKED_BANNER if locked else UNLOCKED_BANNER
        self.box.unlock.visible = self.box.passcode.visible = locked
        self.box.lock.visible = not locked
        if self._on_lock_change is not None:
            self._on_lock_change(self, locked)
        if not locked:
            self.links.unlocked()  # the teacher's page's link, held while it was locked

    # -- notices and status ----------------------------------------------------------------------
    def notify(self, message: str, warning: bool = True) -> None:
        """A notice for this seat only (the shared Commands notices go to every seat)."""
        self._notice = (message, warning, time.monotonic())

    def _current_notice(self) -> tuple[str | None, bool]:
        shared = self.commands.notice
        own = self._notice
        if own is not None and time.monotonic() - own[2] > SEAT_NOTICE_SECONDS:
            own = self._notice = None
        if own is not None and (shared is None or own[2] >= self.commands.notice_time):
            return own[0], own[1]
        return shared, self.commands.notice_is_warning

    @property
    def follow(self) -> bool:
        """Whether this panel's 'follow robot' box is ticked."""
        return bool(self.panels.follow.value)

    def refresh(self, snap: Snapshot, arm_limits: np.ndarray, scored: np.ndarray | None) -> None:
        """Status line, readouts and challenge score (over `scored`, the rows since the lesson loaded), then `sync`."""
        if self.closed:
            return
        self.update_status(snap, arm_limits)
        if scored is not None or self.lessons.current is not None:
            self.lessons.update_score(scored if scored is not None else np.empty((0, 0)))
        self.sync()
        self.reading.show(self.lessons.current)
        self.charts.offer(snap.twin is not None)

    def update_status(self, snap: Snapshot, arm_limits: np.ndarray) -> None:
        """The status line and the Run tab's readouts."""
        p = self.panels
        notice, warning = self._current_notice()
        p.status.content = status_markdown(snap, arm_limits, notice, notice_icon="⚠️" if warning else "ℹ️")
        p.show_stopped(snap.stop is not None)
        set_value(p.sim_time, round(snap.t, 2))
        set_value(p.rtf, round(snap.rtf, 2))
        paused = self.commands.runner.paused or snap.stop is not None
        label = "Play" if paused else "Pause"
        if p.play.label != label:
            p.play.label = label
            p.play.icon = viser.Icon.PLAYER_PLAY if paused else viser.Icon.PLAYER_PAUSE
        self.timeline.refresh()

    # -- keeping up with the other seats ---------------------------------------------------------
    def sync(self, force: bool = False, now: float | None = None) -> None:
        """Show the shared settings if another seat changed them (not while this seat's user is busy)."""
        now = time.monotonic() if now is None else now
        version = self.commands.version
        if not force and (version == self._shown or now - self.touched < SYNC_HOLD):
            return
        self._shown = version
        c = self.commands
        self.panels.set_read_only(c.replay is not None)
        if self.replay is not None:
            self.replay.refresh()
        self.panels.show(c.scenario)
        self.panels.show_run(c.speed, c.spring.k_s, c.spring.F_max)
        self.panels.show_compare(c.compare)
        with self.panels.muted():
            set_value(self.panels.trails, c.show_trails)
        self.lessons.show(c.lesson)

    def show_settings(self) -> None:
        """Show the shared settings now, even while this seat's user is busy."""
        self.sync(force=True)

    def _on_trails(self, event: Any) -> None:
        if self.panels.echo.muted:
            return
        if not self._allowed():
            self._refused()
            return
        self.commands.set_trails(bool(self.panels.trails.value))

    # -- downloads -------------------------------------------------------------------------------
    def _download_client(self, event: Any) -> Any:
        """The browser a download goes to, holding this seat's one download at a time (None: busy or unknown)."""
        client = getattr(event, "client", None) or self.client
        if client is None or not self._afford(client, EXPORT, 0.0):
            return None
        if not self._exporting.acquire(blocking=False):
            self.notify("still preparing your previous download", warning=False)
            return None
        return client  # the caller releases self._exporting when done

    def _download(self, event: Any, kind: str) -> None:
        """Send this browser the run as CSV, PNG or HTML page (one download at a time per seat)."""
        client = self._download_client(event)
        if client is None:
            return
        start = time.monotonic()
        try:
            rec = export.live_recording(self.commands.runner, self.commands.scenario)
            if rec.data.shape[0] < 2:
                self.notify("nothing to download yet: let the simulation run first", warning=False)
                return
            stem = export.file_stem(rec)
            if kind == "csv":
                data = export.csv_bytes(rec)
            elif kind == "html":
                self.notify("preparing the page (a 60 s run takes ~3 s)…", warning=False)
                data = export.page_bytes(rec, self.commands.runner.sim.robot, stem)
            else:
                data = export.figure_bytes(rec, export.twin_recording(self.commands.runner, self.commands.scenario))
            client.send_file_download(f"{stem}.{kind}", data, save_immediately=True)
            self.notify(f"sent {stem}.{kind} ({len(data) / 1e6:.1f} MB)", warning=False)
        except Exception as exc:  # a failed export must not take the server down
            self.notify(f"download failed: {exc!r}")
        finally:
            self._done_exporting(client, start)

    def _done_exporting(self, client: Any, start: float) -> None:
        """Release this seat's download slot; the browser pays the server time it took."""
        self.commands.shares.charge(client, EXPORT, time.monotonic() - start)
        self._exporting.release()

    def _download_chart(self, event: Any, title: str, fmt: str) -> None:
        """Send this browser one live chart as a slide-sized PNG or SVG (app.ui.panel.chart_export)."""
        client = self._download_client(event)
        if client is None:
            return
        start = time.monotonic()
        try:
            if self.commands.runner.sim.recorder.array().shape[0] < 2:
                self.notify("nothing to download yet: let the simulation run first", warning=False)
                return
            name, data = chart_download(self.commands.runner, title, fmt)
            client.send_file_download(name, data, save_immediately=True)
            self.notify(f"sent {name} ({len(data) / 1e3:.0f} kB)", warning=False)
        except KeyError:
            self.notify("that chart is not shown now (the twin has stopped?)", warning=False)
        except Exception as exc:  # a failed export must not take the server down
            self.notify(f"download failed: {exc!r}")
        finally:
            self._done_exporting(client, start)

    def close(self) -> None:
        """The browser left: ignore anything still in flight."""
        self.closed = True
