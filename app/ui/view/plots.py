"""Live uPlot charts over the last ~20 s of simulated time (x axis in simulation seconds)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser
import viser.uplot as up

from app.model.parameters import PSI_NAMES
from app.sim.recorder import COLUMN_INDEX as C
from app.ui.view import palette
from app.ui.view.fast_writes import write_data
from app.ui.view.palette import Series

#: Seconds of simulated time on screen.
WINDOW = 20.0
#: At most this many points per series are sent (the recorder logs at 100 Hz).
MAX_POINTS = 400


@dataclass(frozen=True)
class Chart:
    """One chart: its title, the series (label, colour, dash: app.ui.view.palette) and how to compute them from rows."""

    title: str
    series: tuple[Series, ...]
    values: Callable[[np.ndarray, np.ndarray], list[np.ndarray]]  #: (rows, psi_true) -> y arrays
    y_label: str
    #: The y range always includes [lo, hi] (a physical tolerance around 0), so round-off noise
    #: (F̂ ≈ 5e-16 N, errors ≈ 1e-13 m) is drawn flat at 0 instead of magnified into the whole chart.
    y_floor: tuple[float, float] = (-1.0, 1.0)
    y_scale: up.Scale | None = None  #: a fixed scale instead (the floor then does not apply)
    y_splits: tuple[float, ...] | None = None  #: fixed y ticks (default: uPlot's own, at Y_INCRS)
    y_values: tuple[str, ...] | None = None  #: the labels of fixed ticks (default: uPlot's)
    height: float = 1.0  #: x the panel's chart height
    short: str = ""  #: the title on a projector (presentation mode), where the long one wraps


#: Tick steps uPlot may choose: 1, 2, 5 x 10^k only (its default has 2.5, whose ticks round to unequal
#: labels: 0, 0.003, 0.005, 0.008).
Y_INCRS: tuple[float, ...] = tuple(m * 10.0**k for k in range(-9, 7) for m in (1.0, 2.0, 5.0))
#: Width of the y axis [px]: "-405.64" and "0.0002" fit (52 px cut V's "405.64" to "05.64").
Y_AXIS_SIZE = 60
#: Smallest spacing of y ticks [px] (uPlot's 30 left one labelled tick on a 150 px torque chart).
Y_TICK_SPACE = 22
#: Chart padding [px] (top, right, bottom, left): room for the top tick's label.
PADDING = (10, 20, 0, 0)
#: Ψ̂/Ψ: the arcsinh axis spans ±PSI_RANGE (Theorem 3's square force drives Î_w to ~2600x its value).
PSI_RANGE = 5000.0
_PSI_TICKS = (-1000.0, -100.0, -10.0, -1.0, 0.0, 1.0, 10.0, 100.0, 1000.0)


def y_scale(chart: Chart) -> up.Scale:
    """The chart's y scale: its fixed one, or auto with the floor as uPlot soft limits (mode 1: always)."""
    if chart.y_scale is not None:
        return chart.y_scale
    lo, hi = chart.y_floor
    limits: Any = {"min": {"soft": lo, "mode": 1, "pad": 0.05}, "max": {"soft": hi, "mode": 1, "pad": 0.05}}
    return up.Scale(auto=True, range=limits)


def y_axis(chart: Chart) -> up.Axis:
    """The chart's y axis: wide enough for its labels, ticks at 1-2-5 steps or the chart's own."""
    if chart.y_splits is not None and chart.y_values is not None:
        return up.Axis(size=Y_AXIS_SIZE, splits=chart.y_splits, values=chart.y_values)
    if chart.y_splits is not None:
        return up.Axis(size=Y_AXIS_SIZE, splits=chart.y_splits)
    return up.Axis(size=Y_AXIS_SIZE, incrs=Y_INCRS, space=Y_TICK_SPACE)


#: Errors are drawn in millimetres: uPlot labels ticks with at most 3 decimals, so 0.0005 m would
#: read "0.001" (and 0.0025, 0.0075 m "0.003", "0.008").
MM = 1000.0


def _norm(rows: np.ndarray, a: str, b: str) -> np.ndarray:
    return np.hypot(rows[:, C[a]], rows[:, C[b]])


CHARTS: tuple[Chart, ...] = (
    Chart(
        "Force F (solid) and estimate F̂ (dashed) [N]",
        palette.FORCE,
        lambda r, _: [r[:, C[k]] for k in ("f_x", "f_y", "f_x_hat", "f_y_hat")],
        "N",
        short="F (solid), F̂ (dashed) [N]",
    ),
    Chart(
        # arcsinh axis: linear around the true value 1, logarithmic beyond, so estimates that end
        # 26x or -73x off (Theorem 3 on the paper's trajectory) stay on screen beside those near 1.
        "Estimates Ψ̂ᵢ / Ψᵢ (1 = true value; arcsinh axis)",
        palette.psi_series(PSI_NAMES),
        lambda r, psi: [r[:, C[f"{name}_hat"]] / psi[i] for i, name in enumerate(PSI_NAMES)],
        "ratio",
        y_scale=up.Scale(auto=False, range=(-PSI_RANGE, PSI_RANGE), distr=4, asinh=1.0),
        y_splits=_PSI_TICKS,
        # 0 and -1 unlabelled: on a ±5000 arcsinh axis their labels overlap the one at 1 (the true value)
        y_values=tuple("" if v in (0.0, -1.0) else f"{v:g}".replace("-", "−") for v in _PSI_TICKS),
        height=1.5,
        short="Ψ̂ᵢ / Ψᵢ (arcsinh axis)",
    ),
    Chart(
        "Tracking errors [mm]",
        palette.ERRORS,
        lambda r, _: [MM * _norm(r, "e_x_ee", "e_y_ee"), MM * _norm(r, "e_x_p", "e_y_p")],
        "mm",
        y_floor=(0.0, 1.0),  # norms: from 0; 1 mm shows sub-millimetre convergence
        short="Tracking errors [mm]",
    ),
    Chart(
        "Arm: sin θ₂ (det J_e ∝ sin θ₂; J_e singular at 0)",
        palette.ARM,
        lambda r, _: [np.sin(r[:, C["theta_2"]])],
        "",
        y_scale=up.Scale(auto=False, range=(-1.1, 1.1)),
        y_splits=(-1.0, -0.5, 0.0, 0.5, 1.0),
        short="Arm: sin θ₂",
    ),
    Chart(
        "Torques τ [N m]",
        palette.TORQUES,
        lambda r, _: [r[:, C[k]] for k in ("tau_r", "tau_l", "tau_1", "tau_2")],
        "N m",
        short="Torques τ [N m]",
    ),
    Chart(
        "Lyapunov function V(t)",
        palette.LYAPUNOV,
        lambda r, _: [r[:, C["V"]]],
        "V",
        y_floor=(0.0, 1.0),  # V >= 0: from 0, so a slowly moving V reads 400, not 405.62 / 405.64
        short="Lyapunov V(t)",
    ),
)


def decimate(rows: np.ndarray, max_points: int = MAX_POINTS) -> np.ndarray:
    """Every k-th row so at most ~max_points remain, the newest row always kept."""
    n = rows.shape[0]
    if n <= max_points:
        return rows
    k = int(np.ceil(n / max_points))
    idx = np.arange(n - 1, -1, -k)[::-1]
    return rows[idx]


def chart_data(chart: Chart, rows: np.ndarray, psi_true: np.ndarray) -> tuple[np.ndarray, ...]:
    """(t, y_1, ..., y_n) for uPlot, non-finite values replaced by 0."""
    ys = [
        np.nan_to_num(np.asarray(y, dtype=float), nan=0.0, posinf=0.0, neginf=0.0) for y in chart.values(rows, psi_true)
    ]
    return (rows[:, 0].astype(float), *ys)


def compare_data(rows: np.ndarray, twin_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, ‖e_ee‖ of this run, ‖e_ee‖ of the twin at the same times [mm]; held after the twin stopped)."""
    t = rows[:, 0].astype(float)
    mine = MM * _norm(rows, "e_x_ee", "e_y_ee")
    if twin_rows.shape[0] == 0:
        return t, mine, np.zeros_like(t)
    twin = np.interp(t, twin_rows[:, 0], MM * _norm(twin_rows, "e_x_ee", "e_y_ee"))
    return t, mine, np.nan_to_num(twin, nan=0.0, posinf=0.0, neginf=0.0)


#: The comparison chart's title. Fixed: after a uPlot's title changes (viser 1.1.1), the chart in the
#: page stops moving its x axis with new data (the status line names both controllers instead).
COMPARE_TITLE = "‖e_ee‖ [mm]: this run (solid) vs its twin (dashed)"
#: The comparison chart's axes and series (its data come from `compare_data`).
COMPARE_CHART = Chart(COMPARE_TITLE, palette.COMPARE, lambda r, _: [], "mm", y_floor=(0.0, 1.0))


def uplot_series(chart: Chart, width: float = 1.5) -> tuple[up.Series, ...]:
    """uPlot's series of a chart: the x axis, then a line per series in its colour and dashes."""
    return (
        up.Series(label="t [s]"),
        *(
            up.Series(label=label, stroke=color, width=width, **({"dash": dash} if dash else {}))
            for label, color, dash in chart.series
        ),
    )


class Plots:
    """The live charts; `update` sends the newest window."""

    def __init__(self, gui: viser.GuiApi, height: int = 150) -> None:
        empty = np.zeros(2)
        #: Shown (first) while a comparison twin runs.
        self.compare = gui.add_uplot(
            data=(empty, empty, empty),
            series=uplot_series(COMPARE_CHART),
            title=COMPARE_TITLE,
            scales={"x": up.Scale(time=False, auto=True), "y": y_scale(COMPARE_CHART)},
            axes=(up.Axis(label="t [s]", size=30, labelSize=14), y_axis(COMPARE_CHART)),
            legend=up.Legend(show=True, live=False),
            height=height,
            padding=PADDING,
            visible=False,
        )
        self.handles: list[viser.GuiUplotHandle] = []
        for chart in CHARTS:
            self.handles.append(
                gui.add_uplot(
                    data=(empty, *[empty for _ in chart.series]),
                    series=uplot_series(chart),
                    title=chart.title,
                    scales={"x": up.Scale(time=False, auto=True), "y": y_scale(chart)},
                    axes=(up.Axis(label="t [s]", size=30, labelSize=14), y_axis(chart)),
                    legend=up.Legend(show=True, live=False),
                    height=round(height * chart.height),
                    padding=PADDING,
                )
            )
        self.updates = 0  #: how many times data was sent (tests)
        self._cleared = True  # the charts hold no run's data

    def _clear(self) -> None:
        """Empty every chart: a run restarted at t = 0 must not leave the previous run's window up."""
        empty = np.zeros(2)
        for chart, handle in zip(CHARTS, self.handles, strict=True):
            write_data(handle, (empty, *[empty for _ in chart.series]))
        self._cleared = True

    def update(self, rows: np.ndarray, psi_true: np.ndarray, twin_rows: np.ndarray | None = None) -> None:
        """Show the last WINDOW seconds of `rows` (recorder rows), and of the twin's rows while one runs."""
        if twin_rows is None and self.compare.visible:
            self.compare.visible = False
        if rows.shape[0] < 2:
            if not self._cleared:
                self._clear()
            return
        self._cleared = False
        rows = decimate(rows[rows[:, 0] >= rows[-1, 0] - WINDOW])
        for chart, handle in zip(CHARTS, self.handles, strict=True):
            write_data(handle, chart_data(chart, rows, psi_true))
        if twin_rows is not None:
            write_data(self.compare, compare_data(rows, twin_rows))
            if not self.compare.visible:
                self.compare.visible = True
        self.updates += 1
