"""Keyboard shortcuts of one panel: a handler per token of `app.ui.page.page_script.KEYS`.

The page script (`PageChannel`) forwards a key press as a token; the seat looks it up in its own
`keys` dict, so a feature adds a key with one line (`seat.keys["p"] = handler`). Keys that change
the run pass the panel's gate exactly as the Run tab's buttons do (a locked presenter viewer's do
nothing but say so); view keys (follow) work for everyone, as the view checkboxes do.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from viser._gui_handles import GuiModalHandle

from app.sim.recorder import TIME_TOL
from app.ui.panel.panels import Panels, set_value
from app.ui.run.commands import Commands

#: A key's handler; it gets the browser that pressed it (None when unknown).
KeyHandler = Callable[[Any], None]
#: What → does while live or paused at the present [s of simulated time] (the Step button's 0.1 s).
STEP_SECONDS = 0.1


def seat_keys(commands: Commands, panels: Panels) -> dict[str, KeyHandler]:
    """space play/pause, → step (scrubbed: one log step on), ← one log step back (paused), r reset, f follow."""

    def gated(fn: Callable[[Any], object]) -> KeyHandler:
        safe = commands.guard(fn)

        def call(client: Any) -> None:
            if not panels.gate.allowed():
                panels.gate.refused()
                return
            safe(client)

        return call

    def play(_client: Any) -> None:
        commands.set_paused(not commands.runner.paused)

    def forward(client: Any) -> None:  # the runner and the timeline are read at each press: a replay may have gone live
        timeline = commands.timeline
        cursor, span = timeline.cursor, timeline.span()
        if cursor is not None and span is not None and cursor < span[1] - TIME_TOL:
            timeline.nudge(+1)
        else:
            commands.step(STEP_SECONDS, client)  # the browser pays (app.ui.run.fair_share)

    def back(_client: Any) -> None:
        runner = commands.runner
        if runner.paused or runner.snapshot.stop is not None:
            commands.timeline.nudge(-1)

    def follow(_client: Any) -> None:
        set_value(panels.follow, not panels.follow.value)

    return {
        "space": gated(play),
        "right": gated(forward),
        "left": gated(back),
        "r": gated(lambda _client: commands.reset()),
        "f": follow,
    }


def help_markdown(keys: tuple[tuple[str, str], ...]) -> str:
    """The key map as a table (the help overlay's text)."""
    rows = "\n".join(f"| **{key}** | {what} |" for key, what in keys)
    return (
        f"| key | does |\n|---|---|\n{rows}\n\n"
        "Keys work while the focus is not in a text box, slider or dropdown (click the 3D view first). "
        "In presenter mode a locked viewer's run keys do nothing; f, p and ? are theirs."
    )


class HelpOverlay:
    """The `?` overlay: a modal with the key map, one per browser that asked; `?` again or Esc closes it."""

    def __init__(self, keys: tuple[tuple[str, str], ...]) -> None:
        self._text = help_markdown(keys)
        self._open: dict[int, GuiModalHandle] = {}
        self._lock = threading.Lock()

    def is_open(self, client_id: int) -> bool:
        return client_id in self._open

    def toggle(self, client: Any) -> None:
        """Open the overlay in this browser, or close it if it is open."""
        if client is None:
            return
        with self._lock:
            modal = self._open.pop(client.client_id, None)
            if modal is None:
                self._open[client.client_id] = self._build(client)
        if modal is not None:
            modal.close()

    def close(self, client: Any) -> None:
        """Close the overlay in this browser (Esc), if open."""
        with self._lock:
            modal = None if client is None else self._open.pop(client.client_id, None)
        if modal is not None:
            modal.close()

    def _build(self, client: Any) -> GuiModalHandle:
        gui = client.gui
        with gui.add_modal("Keyboard shortcuts") as modal:
            gui.add_markdown(self._text)
            button = gui.add_button("Close (Esc)")
        button.on_click(lambda _e: self.close(client))
        return modal
