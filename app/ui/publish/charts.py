"""The published page's charts as data: which signals, in which colours, on which axis.

The page draws them itself (page.js, a canvas per chart) with a cursor at the replay's time; this
module only picks and thins the numbers. Colours and titles follow the live app's charts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.control.controllers import ControllerSpec
from app.model.parameters import PSI_NAMES
from app.sim.recorder import COLUMN_INDEX as C
from app.ui.view import palette
from app.ui.view.palette import Series

#: At most this many points per series (a 60 s download holds 6000 rows; a chart is ~500 px wide).
MAX_POINTS = 2000
#: Significant digits kept per value (the charts need ~3; the CSV holds the full numbers).
DIGITS = 5

Values = Callable[[np.ndarray, np.ndarray], list[np.ndarray]]


@dataclass(frozen=True)
class PageChart:
    """One chart of the page: title, series (label, colour, dash: app.ui.view.palette), values, y axis."""

    title: str
    series: tuple[Series, ...]
    values: Values  #: (rows, psi_true) -> one array per series
    unit: str
    asinh: bool = False  #: arcsinh y axis with fixed ticks (the live app's Psi_hat/Psi chart)
    y_range: tuple[float, float] | None = None  #: fixed y range (default: the data's)
    ticks: tuple[float, ...] = ()  #: fixed y ticks (default: the page's own)
    height: float = 1.0  #: x the page's chart height


def _norm(rows: np.ndarray, a: str, b: str) -> np.ndarray:
    return np.hypot(rows[:, C[a]], rows[:, C[b]])


ERRORS = PageChart(
    "Tracking errors ‖e_ee‖, ‖e_p‖ [m]",
    palette.ERRORS,
    lambda r, _: [_norm(r, "e_x_ee", "e_y_ee"), _norm(r, "e_x_p", "e_y_p")],
    "m",
)
FORCE = PageChart(
    "Force F (solid) and estimate F̂ (dashed) [N]",
    palette.FORCE,
    lambda r, _: [r[:, C[k]] for k in ("f_x", "f_y", "f_x_hat", "f_y_hat")],
    "N",
)
PSI = PageChart(
    "Estimates Ψ̂ᵢ / Ψᵢ (1 = true value; arcsinh axis)",
    palette.psi_series(PSI_NAMES),
    lambda r, psi: [r[:, C[f"{name}_hat"]] / psi[i] for i, name in enumerate(PSI_NAMES)],
    "ratio",
    asinh=True,
    y_range=(-300.0, 300.0),
    ticks=(-100.0, -10.0, -1.0, 1.0, 10.0, 100.0),  # no 0: its label would sit on those of ±1
    height=1.4,
)
TORQUES = PageChart(
    "Torques τ [N m]",
    palette.TORQUES,
    lambda r, _: [r[:, C[k]] for k in ("tau_r", "tau_l", "tau_1", "tau_2")],
    "N m",
)


def page_charts(spec: ControllerSpec) -> tuple[PageChart, ...]:
    """The charts of a run: Ψ̂/Ψ only when its controller adapts Ψ (Theorem 3)."""
    return (ERRORS, FORCE, *((PSI,) if spec.adapts_parameters else ()), TORQUES)


def thin(n: int, max_points: int = MAX_POINTS) -> np.ndarray:
    """Indices of every k-th of n rows so at most ~max_points remain, first and last kept."""
    if n <= max_points:
        return np.arange(n)
    idx = np.arange(0, n, int(np.ceil(n / max_points)))
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def _rounded(values: np.ndarray) -> list[float | None]:
    """JSON-ready values, DIGITS significant; non-finite ones become null (a gap)."""
    return [float(f"{v:.{DIGITS}g}") if np.isfinite(v) else None for v in values.tolist()]


def chart_payload(rows: np.ndarray, spec: ControllerSpec, psi_true: np.ndarray) -> dict[str, Any]:
    """{'t': times, 'charts': [{title, unit, series: [{label, color, dash, y}], ...}]} for page.js."""
    keep = thin(rows.shape[0])
    picked = rows[keep]
    charts = []
    for chart in page_charts(spec):
        ys = chart.values(picked, psi_true)
        charts.append(
            {
                "title": chart.title,
                "unit": chart.unit,
                "asinh": chart.asinh,
                "range": chart.y_range,
                "ticks": list(chart.ticks),
                "height": chart.height,
                "series": [
                    {"label": label, "color": color, "dash": list(dash), "y": _rounded(np.asarray(y, dtype=float))}
                    for (label, color, dash), y in zip(chart.series, ys, strict=True)
                ],
            }
        )
    return {"t": [round(float(v), 6) for v in picked[:, 0]], "charts": charts}
