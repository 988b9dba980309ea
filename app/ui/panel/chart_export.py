"""*Download chart*: one live chart as a slide-sized PNG or SVG, drawn by matplotlib from the same data.

The figure is the live chart's window (the last `plots.WINDOW` s of recorder rows, every row rather
than the thinned points the page gets), its series with their labels, colours and dashes, and its
y axis (the Ψ̂/Ψ chart keeps its arcsinh scale and ticks), at 1920 x 1080 px with fonts and lines
sized for a projector. While a comparison twin runs, its chart (this run vs the twin) is offered too.
"""

from __future__ import annotations

import io
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from app.ui.run.sim_thread import SimThread
from app.ui.view.palette import Series
from app.ui.view.plots import CHARTS, COMPARE_CHART, COMPARE_TITLE, WINDOW, Chart, chart_data, compare_data
from app.ui.widgets import set_value

#: Slide size: 16:9, 1920 x 1080 px at DPI.
SLIDE_INCHES, DPI = (12.8, 7.2), 150
#: matplotlib's pyplot-free Figure is per call, but font caches and mathtext are shared: one at a time.
_LOCK = threading.Lock()


@dataclass(frozen=True)
class ChartFigure:
    """What one chart shows now: title, y unit, (label, colour, dash) per series, t and the ys."""

    title: str
    unit: str
    series: tuple[Series, ...]
    t: np.ndarray
    ys: tuple[np.ndarray, ...]
    chart: Chart  #: the live chart's declaration (axes, floor, ticks)


def window(rows: np.ndarray) -> np.ndarray:
    """The rows the live charts show: the last WINDOW seconds."""
    return rows if rows.shape[0] == 0 else rows[rows[:, 0] >= rows[-1, 0] - WINDOW]


def chart_titles(twin: bool) -> tuple[str, ...]:
    """The charts one can download now (the comparison chart first while a twin runs)."""
    return ((COMPARE_TITLE,) if twin else ()) + tuple(c.title for c in CHARTS)


def chart_figure(title: str, rows: np.ndarray, psi_true: np.ndarray, twin_rows: np.ndarray | None) -> ChartFigure:
    """The data of the chart titled `title` (KeyError for another title)."""
    rows = window(rows)
    if title == COMPARE_TITLE:
        if twin_rows is None:
            raise KeyError("no comparison twin runs")
        t, mine, twin = compare_data(rows, twin_rows)
        return ChartFigure(title, COMPARE_CHART.y_label, COMPARE_CHART.series, t, (mine, twin), COMPARE_CHART)
    chart = next((c for c in CHARTS if c.title == title), None)
    if chart is None:
        raise KeyError(title)
    t, *ys = chart_data(chart, rows, psi_true)
    return ChartFigure(chart.title, chart.y_label, chart.series, t, tuple(ys), chart)


def _axes(fig: Any, data: ChartFigure) -> Any:
    from matplotlib.ticker import NullLocator

    ax = fig.add_subplot()
    for (label, color, dash), y in zip(data.series, data.ys, strict=True):
        # matplotlib's dashes are in line widths; the page's are pixels at width 1.5: the same look
        ax.plot(data.t, y, color=color, lw=2.6, ls=(0, tuple(d / 1.5 for d in dash)) if dash else "-", label=label)
    chart = data.chart
    scale: dict[str, Any] = dict(chart.y_scale or {}) if chart is not None else {}
    if scale.get("asinh"):  # the live chart's arcsinh axis (uPlot distr 4)
        ax.set_yscale("asinh", linear_width=float(scale["asinh"]))
    if isinstance(scale.get("range"), tuple):
        ax.set_ylim(*scale["range"])
    elif chart is not None:  # the live chart's floor: its y range always spans this tolerance
        lo, hi = ax.get_ylim()
        ax.set_ylim(min(lo, chart.y_floor[0]), max(hi, chart.y_floor[1]))
    if chart is not None and chart.y_splits:
        labels = chart.y_values or tuple(f"{v:g}".replace("-", "\u2212") for v in chart.y_splits)
        ax.set_yticks(chart.y_splits, labels)
        ax.yaxis.set_minor_locator(NullLocator())
    if data.t.shape[0] > 1:
        ax.set_xlim(float(data.t[0]), float(data.t[-1]))
    ax.set_title(data.title, fontsize=24, pad=14)
    ax.set_xlabel("t [s]", fontsize=20)
    if data.unit:
        ax.set_ylabel(data.unit, fontsize=20)
    ax.tick_params(labelsize=18, width=1.5, length=6)
    ax.grid(True, color="#dddddd", lw=1.0)
    fig.legend(fontsize=17, ncols=min(4, len(data.series)), loc="outside lower center", frameon=False)
    return ax


def chart_bytes(data: ChartFigure, fmt: str) -> bytes:
    """The chart as a 1920 x 1080 PNG or a 12.8 x 7.2 in SVG."""
    from matplotlib.figure import Figure

    if fmt not in ("png", "svg"):
        raise ValueError(f"unknown chart format {fmt!r}")
    with _LOCK:
        fig = Figure(figsize=SLIDE_INCHES, dpi=DPI, layout="constrained")
        _axes(fig, data)
        out = io.BytesIO()
        fig.savefig(out, format=fmt, dpi=DPI, metadata={"Date": None} if fmt == "svg" else None)
    return out.getvalue()


def chart_file_stem(title: str, t_end: float) -> str:
    """'mm-lab_chart_Force_F_red_and_estimate_F_blue_N_t42s': ASCII letters, digits and underscores."""
    words = "".join(ch if ch.isascii() and ch.isalnum() else " " for ch in title).split()
    return f"mm-lab_chart_{'_'.join(words)[:60]}_t{t_end:.0f}s"


class ChartDownload:
    """The Run tab's 'Download a chart' folder: which chart, then PNG or SVG; `send` does the work."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.folder = gui.add_folder("Download a chart (slides)", expand_by_default=False)
        with self.folder:
            self.choice = gui.add_dropdown("chart", chart_titles(twin=False), initial_value=CHARTS[0].title)
            self.buttons = gui.add_button_group("download", ("PNG", "SVG"))
            gui.add_markdown("1920 × 1080 px (SVG: 12.8 × 7.2 in), the chart's last 20 s at full rate.")

    def offer(self, twin: bool) -> None:
        """Offer the comparison chart while a twin runs."""
        titles = chart_titles(twin)
        if tuple(self.choice.options) != titles:
            keep = self.choice.value if self.choice.value in titles else titles[0]
            self.choice.options = titles
            set_value(self.choice, keep)

    def on_download(self, fn: Callable[[Any, str, str], None]) -> None:
        """Call fn(event, chart title, 'png' | 'svg') on a click."""
        self.buttons.on_click(lambda event: fn(event, str(self.choice.value), str(self.buttons.value).lower()))


def chart_download(runner: SimThread, title: str, fmt: str) -> tuple[str, bytes]:
    """(file name, bytes) of one live chart now; KeyError for a chart that is not shown."""
    snap = runner.snapshot
    twin = snap.twin
    data = chart_figure(title, runner.sim.recorder.array(), snap.psi_true, twin.recorder.array() if twin else None)
    t_end = float(data.t[-1]) if data.t.shape[0] else 0.0
    return f"{chart_file_stem(title, t_end)}.{fmt}", chart_bytes(data, fmt)
