"""Presentation mode (key p): one browser's page made for a projector — 1 to 3 large charts, the 3D view large.

It is a view, like *follow robot*: it changes only the page of the browser that asked (a locked
presenter-mode viewer may use it too) and never the run. For that browser the control panel and
the shared Plots panel are minimized, and a panel of its own holds the status line and the charts
chosen (F and F̂, and the tracking errors, to start with; any 1 to 3 of the six), drawn with large
fonts and thick lines, sized to the page. p again (or *Leave presentation*) puts the page back.

The panels are minimized for this browser only (`app.ui.page.layout.collapse_for`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np
import viser
import viser.uplot as up

from app.ui.page.layout import collapse_for
from app.ui.view.fast_writes import write_data
from app.ui.view.plots import CHARTS, PADDING, Chart, chart_data, decimate, uplot_series, y_axis, y_scale
from app.ui.widgets import set_value

#: The charts shown when presentation mode starts (their indices in CHARTS): F vs F̂, the errors.
DEFAULT_CHARTS: tuple[int, ...] = (0, 2)
#: At most this many charts at once: a projector shows three legibly, not six.
MAX_CHARTS = 3
#: Fonts and lines on the projector (canvas fonts of uPlot; the titles and legends by CSS).
AXIS_FONT, LINE_WIDTH = "17px system-ui, sans-serif", 3.0
#: Only in the presenting browser's page (the style sheet is in its own panel), so global rules are safe.
PRESENTATION_CSS = (
    ".u-title { font-size: 21px !important; line-height: 1.3; }"
    " .u-legend { font-size: 17px !important; }"
    " .mantine-TypographyStylesProvider p, .mantine-Checkbox-label { font-size: 18px !important; }"
)
#: Panel width: this share of the page, within [lo, hi] CSS px.
WIDTH_SHARE, WIDTH_BOUNDS = 0.42, (340.0, 820.0)
#: The page size assumed until the page reports its own [CSS px].
DEFAULT_PAGE = (1280, 720)
#: Page height [CSS px] above the charts (tab, Leave, status line, chart choice), and
#: per chart beyond its plot (its title, legend and margins: uPlot's height is the plot's).
PANEL_CHROME, CHART_CHROME = 125, 80


class Removable(Protocol):
    """Widgets that can leave the page (app.ui.page.page_script.PageChannel)."""

    def remove(self) -> None: ...


def chart_height(page_height: float, n: int) -> int:
    """Each of n charts' plot height [px] so that n charts with titles and legends fill a page `page_height` tall."""
    return max(100, round((page_height - PANEL_CHROME) / max(n, 1) - CHART_CHROME))


def panel_width(page_width: float) -> float:
    """The presentation panel's width [CSS px] on a page `page_width` wide."""
    lo, hi = WIDTH_BOUNDS
    return min(max(WIDTH_SHARE * page_width, lo), hi)


class Presentation:
    """One browser's presentation panel: the chart choice, the status line and the large charts."""

    def __init__(
        self,
        client: viser.ClientHandle,
        plot_panel: str,
        on_leave: Callable[[Any], None],
        page: tuple[int, int] | None = None,
        channel: Callable[[viser.GuiApi], Removable] | None = None,
    ) -> None:
        self.client = client
        self._plot_panel = plot_panel
        self._lock = threading.RLock()
        self._restoring = False
        self._status = ""
        gui = client.gui
        page_w, self.page_height = page or DEFAULT_PAGE
        self.panel = gui.add_panel()
        with self.panel.add_tab("Presentation", viser.Icon.PRESENTATION):
            gui.add_html(f"<style>{PRESENTATION_CSS}</style>")
            # first: at the bottom, under charts sized from a page height the page may not have, it was cut off
            self.leave = gui.add_button("Leave presentation (p)", icon=viser.Icon.X)
            self.status = gui.add_markdown("")
            with gui.add_folder("Charts shown (1 to 3)", expand_by_default=False):
                self.choices = [gui.add_checkbox(c.short or c.title, i in DEFAULT_CHARTS) for i, c in enumerate(CHARTS)]
            self.notice = gui.add_markdown("", visible=False)
            self.charts = [self._add_chart(gui, c, i in DEFAULT_CHARTS) for i, c in enumerate(CHARTS)]
            # the keys reach the server through a widget of the page: the minimized panel's is gone
            self.channel = channel(gui) if channel is not None else None
        self.leave.on_click(on_leave)
        for i, box in enumerate(self.choices):
            box.on_update(self._on_choice(i))
        self._resize()
        self.panel.dock_left()
        self.panel.set_width(panel_width(page_w))
        collapse_for(client, self._plot_panel, True)
        gui.main_panel.minimize()

    def _add_chart(self, gui: viser.GuiApi, chart: Chart, visible: bool) -> viser.GuiUplotHandle:
        empty = np.zeros(2)
        return gui.add_uplot(
            data=(empty, *[empty for _ in chart.series]),
            series=uplot_series(chart, width=LINE_WIDTH),
            title=chart.short or chart.title,
            scales={"x": up.Scale(time=False, auto=True), "y": y_scale(chart)},
            axes=(
                up.Axis(size=40, font=AXIS_FONT),  # no "t [s]" label: it would collide with the legend,
                {**y_axis(chart), "size": 84, "font": AXIS_FONT},
            ),
            legend=up.Legend(show=True, live=False),
            height=chart_height(self.page_height, len(DEFAULT_CHARTS)),
            padding=PADDING,
            visible=visible,
        )

    @property
    def shown(self) -> tuple[int, ...]:
        """The indices (in CHARTS) of the charts on screen."""
        return tuple(i for i, box in enumerate(self.choices) if box.value)

    def _on_choice(self, index: int) -> Callable[[Any], None]:
        return lambda _event: self._chosen(index)

    def _chosen(self, index: int) -> None:
        if self._restoring:
            return
        with self._lock:
            shown = self.shown
            if len(shown) > MAX_CHARTS or not shown:
                self._restoring = True
                try:
                    set_value(self.choices[index], not self.choices[index].value)  # put the box back
                finally:
                    self._restoring = False
                self.notice.content = f"Between 1 and {MAX_CHARTS} charts: uncheck one first."
                self.notice.visible = True
                return
            self.notice.visible = False
            for i, handle in enumerate(self.charts):
                handle.visible = i in shown
            self._resize()

    def fit(self, width: int, height: int) -> None:
        """The page was resized: the panel and the charts follow."""
        self.page_height = height
        self.panel.set_width(panel_width(width))
        with self._lock:
            self._resize()

    def _resize(self) -> None:
        height = chart_height(self.page_height, len(self.shown))
        for handle in self.charts:
            if handle.height != height:
                handle.height = height

    def show_status(self, status: str) -> None:
        """The status line (sent only when it changed)."""
        if status != self._status:
            self._status = status
            self.status.content = status

    def update(self, rows: np.ndarray, psi_true: np.ndarray) -> None:
        """Send the charts on screen the window `rows`."""
        if rows.shape[0] < 2:
            return
        rows = decimate(rows)
        for i in self.shown:
            write_data(self.charts[i], chart_data(CHARTS[i], rows, psi_true))

    def remove(self) -> None:
        """Put the page back: the panels expanded, this panel gone."""
        collapse_for(self.client, self._plot_panel, False)
        self.client.gui.main_panel.expand()
        if self.channel is not None:
            self.channel.remove()
        self.panel.remove()


class Presentations:
    """Which browsers of a session present, and their panels: toggled per browser, fed by the render loop."""

    def __init__(self, plot_panel: str) -> None:
        self._plot_panel = plot_panel
        self._lock = threading.Lock()
        self._by_client: dict[int, Presentation] = {}

    def __contains__(self, client_id: int) -> bool:
        return client_id in self._by_client

    def toggle(
        self,
        client: viser.ClientHandle | None,
        page: tuple[int, int] | None = None,
        channel: Callable[[viser.GuiApi], Removable] | None = None,
    ) -> None:
        """Presentation mode on or off for `client`, on a page of size `page` [CSS px] if known."""
        if client is None:
            return
        with self._lock:
            current = self._by_client.pop(client.client_id, None)
            if current is None:
                self._by_client[client.client_id] = Presentation(
                    client, self._plot_panel, lambda e: self.toggle(e.client), page, channel
                )
        if current is not None:
            current.remove()

    def resize(self, width: int, height: int, client: Any) -> None:
        """A page reported its size: refit its panel if it presents."""
        presentation = None if client is None else self._by_client.get(client.client_id)
        if presentation is not None:
            self._each(lambda p: p.fit(width, height) if p is presentation else None)

    def forget(self, client_id: int) -> None:
        """The browser left: drop its panel (its widgets went with its page)."""
        with self._lock:
            self._by_client.pop(client_id, None)

    def active(self) -> Sequence[Presentation]:
        with self._lock:
            return tuple(self._by_client.values())

    def update(self, rows: np.ndarray, psi_true: np.ndarray) -> None:
        """Feed every presenting browser its charts."""
        self._each(lambda p: p.update(rows, psi_true))

    def show_status(self, status: str) -> None:
        """Every presenting browser's status line."""
        self._each(lambda p: p.show_status(status))

    def _each(self, fn: Callable[[Presentation], None]) -> None:
        for presentation in self.active():
            try:
                fn(presentation)
            except Exception:
                self.forget(presentation.client.client_id)
