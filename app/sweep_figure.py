"""The figure of a sweep: a heatmap of one metric over two grid axes, a line (or scatter) over one.

The paper's section-5 value of each varied option is marked (a white star on the map, a dashed line
on a line plot), so a gain map shows where the paper's K = 100, K_f = 5e-3 sit.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure

from app.control.controllers import controller_spec
from app.figures import DPI, STYLE, force_description, save_png
from app.sim.sweep_table import SweepTable

#: What each metric is, for the colour bar or the y axis.
METRIC_LABELS: dict[str, str] = {
    "e_ee_final": "final |e_ee| [m]",
    "e_ee_rms": "RMS |e_ee| over the run [m]",
    "e_ee_max_tail": "max |e_ee| over the final window [m]",
    "f_err_final": "final |F − F̂| [N]",
    "f_settle": "settling time of F̂ [s]: |F − F̂| stays ≤ tol after it",
    "converged": "the controller's claim met (1) or not (0)",
}
Mark = float | str | None


def _numbers(values: list[str]) -> np.ndarray | None:
    try:
        return np.array([float(v) for v in values])
    except ValueError:
        return None


def _ordered(values: list[str]) -> list[str]:
    """Distinct values in ascending order when numeric, else as first seen."""
    distinct = list(dict.fromkeys(values))
    nums = _numbers(distinct)
    return [distinct[i] for i in np.argsort(nums, kind="stable")] if nums is not None else distinct


def _spaced_by_ratio(nums: np.ndarray) -> bool:
    """Positive values over decades, more evenly spaced in log than linearly: a log axis reads them best."""
    x = np.unique(nums)
    if x.size < 2 or x.min() <= 0 or x.max() / x.min() < 20:
        return False
    if x.size == 2:
        return True

    def unevenness(v: np.ndarray) -> float:
        d = np.diff(v)
        return float(d.std() / d.mean())

    return unevenness(np.log(x)) < unevenness(x)


def _sampled(table: SweepTable, name: str) -> tuple[bool, bool]:
    """(drawn from a range, log-uniformly) for a varied name, from the sweep's own record."""
    for spec in table.sweep.get("vary", []):
        key, _, values = str(spec).partition("=")
        if key.strip() == name and ":" in values and "," not in values:
            return True, values.strip().endswith(":log")
    return False, False


def _index_of(mark: Mark, values: list[str]) -> float | None:
    """Where a value sits on a categorical axis of sorted values (interpolated, in log if log-spaced)."""
    if mark is None:
        return None
    if isinstance(mark, str):
        return float(values.index(mark)) if mark in values else None
    nums = _numbers(values)
    if nums is None or not nums.min() <= mark <= nums.max():
        return None
    if _spaced_by_ratio(nums):
        return float(np.interp(math.log(mark), np.log(nums), np.arange(nums.size)))
    return float(np.interp(mark, nums, np.arange(nums.size)))


def _norm(z: np.ndarray) -> Normalize:
    finite = z[np.isfinite(z)]
    if finite.size and finite.min() > 0 and finite.max() / finite.min() > 100:
        return LogNorm(finite.min(), finite.max())
    return Normalize(*(finite.min(), finite.max()) if finite.size else (0.0, 1.0))


def _cell_text(value: float, status: str, duration: float | None) -> str:
    if status not in ("ok", ""):
        return status.replace("_", " ")
    if not math.isfinite(value):  # e.g. F_hat had not settled when the run ended
        return f"> {duration:g} s" if duration else "never"
    return f"{value:.3g}"


def _heatmap(ax: Axes, table: SweepTable, metric: str, marks: dict[str, Mark], labels: dict[str, str]) -> None:
    xn, yn = table.names
    xs, ys = _ordered([r[xn] for r in table.rows]), _ordered([r[yn] for r in table.rows])
    z = np.full((len(ys), len(xs)), np.nan)
    status = np.full(z.shape, "", dtype=object)
    for r in table.rows:
        i, j = ys.index(r[yn]), xs.index(r[xn])
        z[i, j], status[i, j] = table.number(r, metric), r["status"]
    norm = _norm(z)
    duration = table.sweep.get("scenario", {}).get("duration") if metric == "f_settle" else None
    cmap = mpl.colormaps["viridis"].with_extremes(bad="0.82")
    im = ax.imshow(np.ma.masked_invalid(z), origin="lower", aspect="auto", cmap=cmap, norm=norm)
    ax.figure.colorbar(im, ax=ax, label=METRIC_LABELS[metric])
    if z.size <= 400:
        for (i, j), value in np.ndenumerate(z):
            dark = math.isfinite(value) and norm(value) < 0.6
            text = _cell_text(value, str(status[i, j]), duration)
            ax.text(j, i, text, ha="center", va="center", fontsize=7.5, color="white" if dark else "black")
    ax.set_xticks(range(len(xs)), xs, rotation=45 if len(xs) > 8 else 0)
    ax.set_yticks(range(len(ys)), ys)
    ax.set_xlabel(labels.get(xn, xn))
    ax.set_ylabel(labels.get(yn, yn))
    mx, my = _index_of(marks.get(xn), xs), _index_of(marks.get(yn), ys)
    if mx is not None and my is not None:  # a ring, so the cell's number stays readable
        ax.plot([mx], [my], marker="o", ms=30, mfc="none", mec="red", mew=2.2, ls="none")
        ax.set_title(f"red ring: the paper's values ({xn} = {marks[xn]:g}, {yn} = {marks[yn]:g})", loc="right",
                     fontsize=8.5, color="red")  # fmt: skip


def _curves(ax: Axes, table: SweepTable, metric: str, marks: dict[str, Mark], labels: dict[str, str]) -> None:
    """Metric against the first numeric varied option; one series per value of the other, if any."""
    names = list(table.names)
    numeric = [n for n in names if _numbers([r[n] for r in table.rows]) is not None]
    xn = numeric[0] if numeric else names[0]
    series = [n for n in names if n != xn]
    groups = _ordered([r[series[0]] for r in table.rows]) if series else [""]
    sampled, log_range = _sampled(table, xn)
    any_bad = False
    for g in groups:
        rows = [r for r in table.rows if not series or r[series[0]] == g]
        x = _numbers([r[xn] for r in rows])
        xv = x if x is not None else np.array([_ordered([r[xn] for r in table.rows]).index(r[xn]) for r in rows])
        y = np.array([table.number(r, metric) for r in rows])
        order = np.argsort(xv, kind="stable")
        style = "o" if sampled or len(set(xv)) < len(xv) else "-o"
        label = f"{series[0]} = {g}" if series else None
        ax.plot(xv[order], y[order], style, ms=4, alpha=0.8, label=label)
        bad = ~np.isfinite(y)
        if bad.any():  # on the x axis: a run with no value (F_hat never settled, or the run stopped)
            ax.plot(xv[bad], np.zeros(bad.sum()), "x", color="tab:red", ms=7, mew=2, clip_on=False,
                    transform=ax.get_xaxis_transform(), label=None if any_bad else "no value (see status)")  # fmt: skip
            any_bad = True
    x_all = _numbers([r[xn] for r in table.rows])
    if log_range or (x_all is not None and not sampled and _spaced_by_ratio(x_all)):
        ax.set_xscale("log")
    y_all = np.array([table.number(r, metric) for r in table.rows])
    finite = y_all[np.isfinite(y_all)]
    if finite.size and finite.min() > 0 and finite.max() / finite.min() > 100:
        ax.set_yscale("log")
    mark = marks.get(xn)
    if isinstance(mark, float):
        ax.axvline(mark, color="0.3", ls="--", lw=1, label="the paper's value")
    ax.set_xlabel(labels.get(xn, xn))
    ax.set_ylabel(METRIC_LABELS[metric])
    if series or any_bad or isinstance(mark, float):
        ax.legend(fontsize=8.5)


def sweep_figure(
    table: SweepTable,
    metric: str,
    marks: dict[str, Mark],
    labels: dict[str, str],
    title: str,
    size: tuple[float, float] = (8.5, 5.6),
) -> Figure:
    """The map (two grid axes) or the curves (otherwise) of one metric; grey cells/red crosses: undefined."""
    with mpl.rc_context(STYLE):
        fig = Figure(figsize=size, dpi=DPI, layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(1, 1, 1)
        two_grids = len(table.names) == 2 and not table.sweep.get("samples")
        if two_grids:
            _heatmap(ax, table, metric, marks, labels)
            ax.grid(False)
        else:
            _curves(ax, table, metric, marks, labels)
        fig.suptitle(title, fontsize=10.5)
    return fig


def save_sweep_figure(
    table: SweepTable, metric: str, path: Path, marks: dict[str, Mark], labels: dict[str, str]
) -> None:
    """Draw and write the sweep's figure as PNG."""
    sc = table.sweep.get("scenario", {})
    base = f"{controller_spec(sc['controller']).title}, {force_description(sc)}" if sc else "mm-lab sweep"
    title = f"{base}\n{len(table.rows)} runs of {sc.get('duration', '?')} s; varied: {', '.join(table.names)}"
    save_png(sweep_figure(table, metric, marks, labels, title), path)
