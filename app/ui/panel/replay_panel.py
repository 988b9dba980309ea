"""The panel's replay box: what is replayed, why the settings are read only, and "Run this scenario live".

Shown under the status line while the session replays a recording (`mm-lab serve --replay`); the
button is an input like the others (a locked presenter viewer's is disabled and refused) and
stays enabled in the read-only panel. Once the session runs live, the box hides.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import viser

from app.control.controllers import is_controller_file
from app.sim.recording_io import SavedRun
from app.ui.literal import literal
from app.ui.run.commands import Commands, untrusted_file
from app.ui.run.replay import replay_name
from app.ui.widgets import GuardedPanel, guarded

LIVE_HINT = (
    "Start a simulation of the recording's scenario from t = 0 (the settings can be changed then); "
    "the recording stays as the translucent twin until Reset"
)


def _summary(run: SavedRun) -> str:
    """'adaptive controller, square force, paper path'; a file's: 'my estimator (my_file.py), ...'."""
    sc, spec = run.scenario, run.recording.spec
    controller = Path(sc.controller).name if is_controller_file(sc.controller) else sc.controller
    if spec is not None and spec.from_file:
        controller = f"{spec.title} ({controller})"  # the file's recorded name: shown, never loaded
    return f"{controller} controller, {sc.force} force, {sc.trajectory} path"


def runnable(commands: Commands) -> bool:
    """Whether the replayed scenario may run live here (a controller file must be named on the command line)."""
    replay = commands.replay
    if replay is None:
        return False
    controller = replay.run.scenario.controller
    return not is_controller_file(controller) or commands.choices.file_for(controller) is not None


def banner(commands: Commands) -> str:
    """What the replay box says: the file, where the rows come from, why the settings are read only."""
    replay = commands.replay
    if replay is None:
        return ""
    run, name = replay.run, literal(replay_name(replay.run))
    text = (
        f"**Replay of {name}** ({literal(_summary(run))}, {run.duration:.2f} s): the robot, "
        "arrows, trails and charts are the file's rows, and no simulation runs. The settings in the tabs are "
        "the recording's, **read only**: a recorded run cannot be changed."
    )
    if run.cut:
        text += f"  \n⚠️ {literal(run.cut)}."
    if not runnable(commands):
        return f"{text}  \n{literal(untrusted_file(run.scenario.controller, replay_name(run)))}."
    return f"{text} *Run this scenario live* simulates them from t = 0 (the recording as the translucent twin)."


class ReplayControls:
    """The replay box of one panel: its text and the 'Run this scenario live' button."""

    def __init__(self, gui: viser.GuiApi, inputs: GuardedPanel, commands: Commands) -> None:
        """Made in the current container (the panel, under the status line)."""
        self.commands = commands
        text = banner(commands)
        self.text = gui.add_markdown(text, visible=bool(text))
        self.button = gui.add_button(
            "Run this scenario live",
            icon=viser.Icon.PLAYER_PLAY,
            color="green",
            hint=LIVE_HINT,
            visible=runnable(commands),
        )
        self.button.on_click(guarded(inputs, commands, self._on_live))
        self.controls: list[Any] = [self.button]  #: disabled while the panel is locked, kept while read only

    def _on_live(self, _: Any) -> None:
        self.commands.run_live()

    def refresh(self) -> None:
        """Hide the box once the session runs live."""
        if self.commands.replay is None:
            for handle in (self.text, self.button):
                if handle.visible:
                    handle.visible = False
