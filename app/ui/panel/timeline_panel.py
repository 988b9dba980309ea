"""The Run tab's timeline: a slider over the recorded history, what it shows, and "Resume from here".

One per seat (each browser's panel in presenter and lab modes), all on their session's `Timeline`:
dragging the slider pauses the run and shows that instant everywhere the session is drawn; the
seat's `refresh` (the status rate) moves the slider along while live and shows the cursor while
scrubbed. Both inputs are settings: a locked viewer's are disabled and refused like any other.
"""

from __future__ import annotations

import math
from typing import Any

import viser

from app.sim.recorder import TIME_TOL
from app.ui.run.commands import Commands
from app.ui.run.fair_share import INPUT
from app.ui.run.sim_thread import LIVE_LOG_SECONDS
from app.ui.run.timeline import LIVE_TEXT, Timeline
from app.ui.widgets import GuardedPanel, guarded, set_value

SLIDER_HINT = (
    f"The recorded history (the last {LIVE_LOG_SECONDS:g} s at least): drag to pause and see the robot, arrows, "
    "trails and charts at that instant; ← → one log step; Play returns to the present"
)
RESUME_HINT = (
    "Restart the simulation from the state at this instant with the current settings (change a gain "
    "first); the original continuation stays as the translucent twin until Reset"
)


class TimelineControls:
    """The slider labelled 'timeline', its readout and the 'Resume from here' button of one panel."""

    def __init__(self, gui: viser.GuiApi, inputs: GuardedPanel, commands: Commands) -> None:
        """Made in the current container (the Run tab, right under Play, Step, Reset)."""
        self.commands = commands
        self._echo = inputs.echo
        self.step = self.timeline.log_dt
        self.slider = gui.add_slider("timeline", min=0.0, max=1.0, step=self.step, initial_value=0.0, hint=SLIDER_HINT)
        self.readout = gui.add_markdown(LIVE_TEXT)
        self.resume = gui.add_button("Resume from here", icon=viser.Icon.GIT_BRANCH, visible=False, hint=RESUME_HINT)
        self.slider.on_update(guarded(inputs, commands, self._on_slider))
        self.resume.on_click(guarded(inputs, commands, self._on_resume))
        self.controls: list[Any] = [self.slider, self.resume]  #: disabled while the panel is locked

    @property
    def timeline(self) -> Timeline:
        """The session's timeline now (a replay's, or the live run's once it runs live)."""
        return self.commands.timeline

    def _on_slider(self, event: Any) -> None:
        value = self.slider.value
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            self.commands.notify("refused a timeline position that is not a number")
            return
        self.commands.afford(getattr(event, "client", None), INPUT)  # the browser pays (app.ui.run.fair_share)
        self.timeline.scrub(float(value))

    def _on_resume(self, event: Any) -> None:
        self.commands.afford(getattr(event, "client", None), INPUT)
        t = self.timeline.cursor
        self.timeline.branch()
        self.commands.notify(
            f"resumed from t = {t:.2f} s with the current settings; the translucent robot is the original run",
            warning=False,
        )

    def refresh(self) -> None:
        """Follow the present while live, the cursor while scrubbed (the status rate)."""
        span = self.timeline.span()
        if span is None:
            return
        t0, t1 = span
        cursor = self.timeline.cursor
        value = t1 if cursor is None else cursor
        hi = max(t1, t0 + self.step)
        slider = self.slider
        with self._echo.mute():
            if abs(slider.min - t0) > TIME_TOL:
                slider.min = t0
            if abs(slider.max - hi) > TIME_TOL:
                slider.max = hi
            if abs(float(slider.value) - value) > 0.5 * self.step:
                set_value(slider, value)
        scrubbed = cursor is not None and cursor < t1 - TIME_TOL and self.timeline.can_branch
        if self.resume.visible != scrubbed:
            self.resume.visible = scrubbed
        text = self.timeline.readout(span)
        if self.readout.content != text:
            self.readout.content = text
