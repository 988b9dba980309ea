"""Where the panels sit on one browser's page: narrower on small screens, minimized for presentation mode.

viser places a panel for every browser in the panel's scope; the shared Plots panel is in the
server's scope, so a change for one browser is sent to that browser only, as viser's own
client-scoped placement message (`collapse_for`, `width_for`): a client-scoped GuiApi's commands
carry its own run id, which the page takes as a fresh, deliberate command.

Widths [CSS px] by page width: from WIDE up the panels keep their widths (Plots 380 px, the
control panel viser's default); from viser's mobile breakpoint (576 px: below it the panels are
sections of a bottom sheet, the Plots section among them) up to WIDE both are narrower, so at
1024 x 768 the 3D view between them keeps ~400 px and the robot in it.
"""

from __future__ import annotations

import threading

import viser
from viser import _messages
from viser._gui_handles import CONTROL_PANEL_ID

#: Page widths [CSS px]: below MOBILE viser shows a bottom sheet; from WIDE the default widths.
MOBILE, WIDE = 576, 1200
#: The Plots panel's width [CSS px] on a wide page and on a small one; the control panel's on a small one.
PLOTS_WIDTH, PLOTS_NARROW, CONTROL_NARROW = 380.0, 290.0, 320.0


def collapse_for(client: viser.ClientHandle, panel_uuid: str, collapsed: bool) -> None:
    """Minimize or expand a panel in this browser only (whatever scope the panel was made in)."""
    gui = client.gui
    gui._websock_interface.queue_message(
        _messages.GuiSetPanelCollapsedMessage(
            panel_uuid, collapsed, counter=gui._next_layout_counter(), run_id=gui._layout_run_id
        )
    )


def width_for(client: viser.ClientHandle, panel_uuid: str, width: float | None) -> None:
    """Set a panel's width [CSS px] in this browser only (None: back to its default)."""
    gui = client.gui
    gui._websock_interface.queue_message(
        _messages.GuiSetPanelWidthMessage(
            panel_uuid, width, counter=gui._next_layout_counter(), run_id=gui._layout_run_id
        )
    )


def size_class(width: int) -> str:
    """'mobile', 'small' or 'wide' for a page `width` CSS px wide."""
    return "mobile" if width < MOBILE else "small" if width < WIDE else "wide"


class PageFit:
    """Fits one session's panels to each browser's page as the pages report their sizes."""

    def __init__(self, plot_panel: str) -> None:
        self._plot_panel = plot_panel
        self._classes: dict[int, str] = {}
        self._lock = threading.Lock()

    def fit(self, width: int, height: int, client: viser.ClientHandle | None) -> None:
        """A page reported its size: narrow or restore its panels when its size class changed."""
        if client is None:
            return
        kind = size_class(width)
        with self._lock:
            if self._classes.get(client.client_id, "wide") == kind:
                self._classes[client.client_id] = kind
                return
            self._classes[client.client_id] = kind
        if kind == "small":
            width_for(client, self._plot_panel, PLOTS_NARROW)
            client.gui.main_panel.set_width(CONTROL_NARROW)
        elif kind == "wide":
            width_for(client, self._plot_panel, PLOTS_WIDTH)
            width_for(client, CONTROL_PANEL_ID, None)

    def forget(self, client_id: int) -> None:
        with self._lock:
            self._classes.pop(client_id, None)
