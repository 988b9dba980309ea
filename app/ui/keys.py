"""Keyboard shortcuts of one panel: a handler per token of `app.ui.page_script.KEYS`.

The page script (`PageChannel`) forwards a key press as a token; the seat looks it up in its own
`keys` dict, so a feature adds a key with one line (`seat.keys["p"] = handler`). Keys that change
the run pass the panel's gate exactly as the Run tab's buttons do (a locked presenter viewer's do
nothing but say so); view keys (follow) work for everyone, as the view checkboxes do.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from app.sim.recorder import TIME_TOL
from app.ui.commands import Commands
from app.ui.panels import Panels, set_value

#: A key's handler; it gets the browser that pressed it (None when unknown).
KeyHandler = Callable[[Any], None]
#: What → does while live or paused at the present [s of simulated time] (the Step button's 0.1 s).
STEP_SECONDS = 0.1


def seat_keys(commands: Commands, panels: Panels) -> dict[str, KeyHandler]:
    """space play/pause, → step (scrubbed: one log step on), ← one log step back (paused), r reset, f follow."""

    def gated(fn: Callable[[], object]) -> KeyHandler:
        safe = commands.guard(fn)

        def call(_client: Any) -> None:
            if not panels.gate.allowed():
                panels.gate.refused()
                return
            safe()

        return call

    def play() -> None:
        commands.set_paused(not commands.runner.paused)

    def forward() -> None:  # the runner and the timeline are read at each press: a replay may have gone live
        timeline = commands.timeline
        cursor, span = timeline.cursor, timeline.span()
        if cursor is not None and span is not None and cursor < span[1] - TIME_TOL:
            timeline.nudge(+1)
        else:
            commands.step(STEP_SECONDS)

    def back() -> None:
        runner = commands.runner
        if runner.paused or runner.snapshot.stop is not None:
            commands.timeline.nudge(-1)

    def follow(_client: Any) -> None:
        set_value(panels.follow, not panels.follow.value)

    return {
        "space": gated(play),
        "right": gated(forward),
        "left": gated(back),
        "r": gated(commands.reset),
        "f": follow,
    }
