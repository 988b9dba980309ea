"""The Run tab, made in one place, top to bottom: Play, Step, Reset, the timeline, the speed and the readouts,
the trajectory, the view options and their keys, the 3D view's legend, the downloads and *Copy link*.

`run_tab` makes every widget of the tab in the order it shows and returns them as the `Panels`
fields it fills (app.ui.panel.panels); the inputs a locked panel disables and those a replay keeps
are read from it there (`run_controls`, `run_playback`). Its declared settings (speed, trajectory,
any later setting of tab "Run") are widgets of app.sim.settings' registry; the seat wires the
buttons that act on the seat (the downloads, the view keys).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import viser

from app.sim.settings import Setting, setting
from app.ui.lessons.lessons_view import LessonsView
from app.ui.panel.chart_export import ChartDownload
from app.ui.panel.link_panel import LinkDesk
from app.ui.panel.panel_text import SCENE_LEGEND
from app.ui.panel.setting_widgets import SettingWidget, add_tab_settings
from app.ui.panel.timeline_panel import TimelineControls
from app.ui.run.commands import Commands
from app.ui.widgets import Inputs

#: The Run tab's settings placed by hand among its other widgets (any other setting of the tab follows them).
PLACED = ("speed", "trajectory")


def run_tab(
    gui: viser.GuiApi,
    inputs: Inputs,
    commands: Commands,
    value: Callable[[Setting], Any],
    lessons: LessonsView,
    notify: Callable[[str, bool], None],
    after: Callable[[], None],
) -> dict[str, Any]:
    """Every widget of the Run tab (made in the current container, the tab), by its `Panels` field.

    `lessons`, `notify` and `after` are the link desk's: a page's link loads a lesson, says what it did
    and shows the settings it changed.
    """
    bounds = inputs.bounds
    play = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE, hint="Pause or resume the simulation")
    step = gui.add_button("Step 0.1 s", icon=viser.Icon.PLAYER_TRACK_NEXT, hint="Pause and advance 0.1 s")
    reset = gui.add_button("Reset", icon=viser.Icon.REFRESH, hint="Back to t = 0 with the same settings")
    timeline = TimelineControls(gui, inputs, commands)
    speed = SettingWidget(gui, setting("speed"), value(setting("speed")), bounds)
    sim_time = gui.add_number("sim time [s]", 0.0, step=0.01, disabled=True)
    rtf = gui.add_number("real-time ×", 0.0, step=0.01, disabled=True, hint="Measured simulated s per wall s")
    trajectory = SettingWidget(gui, setting("trajectory"), value(setting("trajectory")), bounds)
    later = add_tab_settings(gui, "Run", value, bounds, skip=PLACED)
    follow = gui.add_checkbox("follow robot", True, hint="Keep the camera on the platform")
    trails = gui.add_checkbox("paths & trails", True, hint="Desired paths (light) and last 10 s (dark)")
    present = gui.add_button("Presentation mode (p)", icon=viser.Icon.PRESENTATION)
    shortcuts = gui.add_button("Keyboard shortcuts (?)", icon=viser.Icon.KEYBOARD)
    gui.add_markdown(SCENE_LEGEND)
    return {
        "play": play,
        "step": step,
        "reset": reset,
        "timeline": timeline,
        "sim_time": sim_time,
        "rtf": rtf,
        "follow": follow,
        "trails": trails,
        "present": present,
        "shortcuts": shortcuts,
        "settings": {"speed": speed, "trajectory": trajectory, **later},
        **_downloads(gui),
        "charts": ChartDownload(gui),
        "links": LinkDesk(gui, commands, lessons, notify, after),
    }


def _downloads(gui: viser.GuiApi) -> dict[str, viser.GuiButtonHandle]:
    """The run's downloads: CSV, page, figure (the chart download follows them)."""
    download_csv = gui.add_button(
        "Download CSV",
        icon=viser.Icon.FILE_DOWNLOAD,
        hint="Every signal of the last 60 s, the columns of `mm-lab run --out`, with the scenario: "
        "`mm-lab run --from FILE` replays it",
    )
    download_page = gui.add_button(
        "Download page",
        icon=viser.Icon.WORLD_WWW,
        hint="The same rows as one HTML page that plays offline (3D replay, charts, scenario): `mm-lab publish`",
    )
    download_png = gui.add_button(
        "Download figure",
        icon=viser.Icon.PHOTO,
        hint="This run drawn like the paper's figures (PNG); with a twin, the two side by side like Fig. 3",
    )
    return {"download_csv": download_csv, "download_page": download_page, "download_png": download_png}


def run_controls(fields: dict[str, Any]) -> list[Any]:
    """The Run tab's inputs a locked panel disables, but its settings' (those come with the settings)."""
    return [fields["play"], fields["step"], fields["reset"], fields["trails"], *fields["timeline"].controls]


def run_playback(fields: dict[str, Any]) -> list[Any]:
    """The Run tab's inputs a replay keeps: Play, Step, Reset, the trails, the speed, the timeline."""
    speed = fields["settings"]["speed"].inputs
    return [fields["play"], fields["step"], fields["reset"], fields["trails"], *speed, fields["timeline"].slider]
