"""Figures in the paper's style: the panels of one Recording, two side by side, PNG output.

`figure_for_recording` draws any single Recording (the live app's "Download figure");
`comparison_figure` two runs side by side (Fig. 3's layout); `app.paper_figures` uses both to
redraw the paper's Figs. 3-9.

Only `matplotlib.figure.Figure` with the Agg canvas is used (no pyplot and its figure manager;
STYLE is applied with `rc_context` while a figure is built), so nothing here needs a display and
nothing imports viser.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure, SubFigure

from app.atomic import write_bytes
from app.control.controllers import ForceSource
from app.model.parameters import PSI_NAMES, PSI_UNITS
from app.sim.claims import recorded_spec, summarize
from app.sim.forces import recorded_force
from app.sim.recorder import Recording

DPI = 110  #: PNG resolution [dots per inch]; the committed figures use it
WIDTH = 15.0  #: figure width [in]
STYLE: dict[Any, Any] = {  # rcParams for every figure drawn here
    "font.size": 10,
    "axes.titlesize": 10.5,
    "axes.labelsize": 10,
    "legend.fontsize": 8.5,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.4,
}
C_EE, C_P = "tab:blue", "tab:orange"  #: end-effector and platform colours
C_X, C_Y = "tab:blue", "tab:red"  #: x and y components
PSI_LABELS: tuple[tuple[str, str], ...] = tuple((n[0], n[2:]) for n in PSI_NAMES)  #: ("m", "c") for $m_c$


# -- helpers -----------------------------------------------------------------------------------
@lru_cache(maxsize=1)
def _psi_nominal() -> np.ndarray:
    from app.model.parameters import psi_from_model
    from app.model.robot import load_robot

    return psi_from_model(load_robot().model)


def true_psi(rec: Recording) -> np.ndarray:
    """The plant's Psi [kg, kg m^2]: the one the recording carries (its robot's URDF x param_scale).

    Recordings without one (older CSVs) fall back to the shipped URDF x param_scale. A payload
    changes link 2's centre of mass, which Psi cannot describe; it is not included.
    """
    if rec.psi_true is not None:
        return np.asarray(rec.psi_true, dtype=float)
    return _psi_nominal() * float(rec.scenario.get("param_scale", 1.0))


def force_description(scenario: dict[str, Any]) -> str:
    """'constant force F = [50, 20] N' and the like, from a scenario dict."""
    profile = recorded_force(scenario)  # each profile says what it is: nothing here switches on a name
    return profile.describe() if profile is not None else f"force {scenario.get('force')}"


def default_title(rec: Recording) -> str:
    """'Force and parameter estimation (Theorem 3), constant force F = [50, 20] N'."""
    return f"{recorded_spec(rec).title}, {force_description(rec.scenario)}"


def _no_math(text: str) -> str:
    """Text matplotlib draws as written: a controller file's name may hold '$' (mathtext, or an error if odd)."""
    return text.replace("$", r"\$")


def _new_figure(height: float) -> Figure:
    fig = Figure(figsize=(WIDTH, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _status_note(ax: Axes, rec: Recording) -> None:
    if rec.status != "ok":
        ax.text(
            0.5,
            0.5,
            f"run stopped: {rec.status}",
            transform=ax.transAxes,
            ha="center",
            color="crimson",
            fontsize=11,
            bbox={"fc": "white", "ec": "crimson"},
        )


def _positive(values: np.ndarray) -> np.ndarray:
    """Values for a log axis: exact zeros (e.g. F - F_hat of a perfect sensor) become gaps."""
    return np.where(values > 0, values, np.nan)


# -- panels ------------------------------------------------------------------------------------
def plot_paths(ax: Axes, rec: Recording) -> None:
    """End-effector and platform point in the plane, actual (solid) vs desired (dashed) [m]."""
    for name, colour, label in (("ee", C_EE, "end-effector"), ("p", C_P, "platform")):
        x, y = rec.column(f"x_{name}"), rec.column(f"y_{name}")
        ax.plot(rec.column(f"x_{name}_d"), rec.column(f"y_{name}_d"), "--", color="k", lw=1.0, alpha=0.6)
        ax.plot(x, y, color=colour, label=f"{label} (actual)")
        ax.plot(x[0], y[0], "o", color=colour, ms=5)
    ax.plot([], [], "--", color="k", lw=1.0, alpha=0.6, label=r"desired $X_d(t)$")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + 0.3 * (hi - lo))  # head room for the legend above the paths
    ax.legend(loc="upper center", ncols=3)
    _status_note(ax, rec)


def plot_errors(ax: Axes, rec: Recording, kind: str) -> None:
    """Task-space errors e = X_d - X (kind 'e', [m]) or their rates (kind 'edot', [m/s])."""
    unit = "m" if kind == "e" else "m/s"
    sym = "e" if kind == "e" else r"\dot e"
    t = rec.column("t")
    for name, part, colour, style in (
        ("x_ee", "x", C_EE, "-"),
        ("y_ee", "y", C_EE, "--"),
        ("x_p", "x", C_P, "-"),
        ("y_p", "y", C_P, "--"),
    ):
        body = "end-effector" if name.endswith("ee") else "platform"
        ax.plot(t, rec.column(f"{kind}_{name}"), style, color=colour, label=f"${sym}_{part}$ {body}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"${sym}$ [{unit}]")
    ax.legend(loc="best", ncols=2)


def plot_error_norms(ax: Axes, rec: Recording) -> None:
    """|e_ee| and |e_p| [m] on a log scale, so the final (small) error stays visible."""
    t = rec.column("t")
    s = summarize(rec)
    for name, colour, label in (("ee", C_EE, "end-effector"), ("p", C_P, "platform")):
        e = np.hypot(rec.column(f"e_x_{name}"), rec.column(f"e_y_{name}"))
        ax.semilogy(t, _positive(e), color=colour, label=f"{label}, final {s[f'final_e_{name}']:.3g} m")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("$|e|$ [m] (log)")
    ax.legend(loc="best")


def plot_force_error(ax: Axes, rec: Recording) -> None:
    """|F - F_hat| [N] on a log scale, with its RMS and final value in the legend."""
    t = rec.column("t")
    err = np.hypot(rec.column("f_x") - rec.column("f_x_hat"), rec.column("f_y") - rec.column("f_y_hat"))
    s = summarize(rec)
    label = f"RMS {s['rms_force_error']:.3g} N, final {s['final_force_error']:.3g} N"
    ax.semilogy(t, _positive(err), color="k", label=label)
    if not np.any(err > 0):
        ax.text(0.5, 0.5, r"$\hat F = F$ exactly", transform=ax.transAxes, ha="center")
        ax.set_yscale("linear")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$|F - \hat F|$ [N] (log)")
    ax.legend(loc="best")


_FORCE_HAT_LABELS = {
    ForceSource.NONE: r"$\hat F = 0$ (not compensated)",
    ForceSource.SENSOR: "sensor reading",
    ForceSource.ESTIMATE: r"$\hat F$ (estimated)",
}


def _force_hat_label(rec: Recording) -> str:
    return _FORCE_HAT_LABELS[recorded_spec(rec).force_source]


def plot_force(ax: Axes, rec: Recording, axis: str) -> None:
    """True force F (dashed) and the controller's F_hat (solid) along one axis [N]."""
    t = rec.column("t")
    colour = C_X if axis == "x" else C_Y
    ax.plot(t, rec.column(f"f_{axis}"), "--", color="k", lw=1.2, label=f"$F_{axis}$ (applied)")
    ax.plot(t, rec.column(f"f_{axis}_hat"), color=colour, label=_force_hat_label(rec))
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"$F_{axis}$ [N]")
    ax.legend(loc="best")


def plot_torques(ax: Axes, rec: Recording, joints: str) -> None:
    """Input torques tau [N m] of the wheels (joints 'wheels') or of the arm ('arm')."""
    t = rec.column("t")
    names = (("tau_r", r"$\tau_r$ right wheel"), ("tau_l", r"$\tau_l$ left wheel"))
    if joints == "arm":
        names = (("tau_1", r"$\tau_1$ joint 1"), ("tau_2", r"$\tau_2$ joint 2"))
    for (col, label), colour in zip(names, ("tab:green", "tab:purple"), strict=True):
        ax.plot(t, rec.column(col), color=colour, label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\tau$ [N m]")
    ax.legend(loc="best")


def plot_psi(axes: Sequence[Axes], rec: Recording) -> None:
    """Each estimated parameter Psi_hat_i (solid) against the plant's Psi_i (dashed), own y-axis each."""
    t = rec.column("t")
    psi = true_psi(rec)
    for ax, name, (sym, sub), unit, value in zip(axes, PSI_NAMES, PSI_LABELS, PSI_UNITS, psi, strict=True):
        est = rec.column(f"{name}_hat")
        ax.plot(t, est, color="tab:green", label=rf"$\hat{{{sym}}}_{sub}$ final {est[-1]:.3g}")
        ax.axhline(value, ls="--", color="k", lw=1.2, label=f"true {value:.3g}")
        ax.set_title(f"${sym}_{sub}$ [{unit.replace('^2', '²')}]")
        ax.set_xlabel("t [s]")
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
        ax.legend(loc="best")


# -- figures -----------------------------------------------------------------------------------
def figure_for_recording(rec: Recording, title: str | None = None) -> Figure:
    """One run on one page: paths, errors, force vs estimate, torques and (adaptive) Psi_hat.

    Args:
        rec: a finished or stopped run.
        title: the figure's title; default names the controller and the force.

    Returns:
        A matplotlib Figure (Agg canvas); save it with `fig.savefig(path)` or `figure_png`.
    """
    adaptive = recorded_spec(rec).adapts_parameters
    with mpl.rc_context(STYLE):
        fig = _new_figure(14.6 if adaptive else 10.2)
        rows = (2.6, 5.6, 4.4) if adaptive else (2.6, 5.6)
        subs: Any = fig.subfigures(len(rows), 1, height_ratios=rows)  # an array of SubFigure (len(rows) > 1)
        ax = subs[0].subplots()
        plot_paths(ax, rec)
        ax.set_title("(a) planar paths: actual (solid) vs desired (dashed)")
        _draw_signal_grid(subs[1], rec)
        if adaptive:
            psi_axes = subs[2].subplots(2, 4)
            plot_psi(list(psi_axes.ravel()), rec)
            subs[2].suptitle(
                r"(j) estimated parameters $\hat\Psi$ (solid) vs true $\Psi$ (dashed), each on its own scale",
                fontsize=10.5,
            )
        fig.suptitle(title or _no_math(default_title(rec)), fontsize=13, fontweight="bold")
    return fig


def _draw_signal_grid(sub: SubFigure, rec: Recording) -> None:
    axes = sub.subplots(2, 4)
    plot_errors(axes[0, 0], rec, "e")
    axes[0, 0].set_title(r"(b) position errors $e = X_d - X$")
    plot_errors(axes[0, 1], rec, "edot")
    axes[0, 1].set_title(r"(c) velocity errors $\dot e = \dot X_d - \dot X$")
    plot_error_norms(axes[0, 2], rec)
    axes[0, 2].set_title("(d) tracking-error norms")
    plot_force_error(axes[0, 3], rec)
    axes[0, 3].set_title("(e) force-estimation error")
    plot_force(axes[1, 0], rec, "x")
    axes[1, 0].set_title("(f) force, x: applied vs estimated")
    plot_force(axes[1, 1], rec, "y")
    axes[1, 1].set_title("(g) force, y: applied vs estimated")
    plot_torques(axes[1, 2], rec, "wheels")
    axes[1, 2].set_title("(h) wheel torques")
    plot_torques(axes[1, 3], rec, "arm")
    axes[1, 3].set_title("(i) arm torques")


def comparison_figure(left: Recording, right: Recording, title: str) -> Figure:
    """Fig. 3's layout: two runs side by side (a1/b1/c1 vs a2/b2/c2), each column on its own axes.

    A row d1/d2 the paper does not have shows |e| on a log scale: how small "zero" error is.
    """
    with mpl.rc_context(STYLE):
        fig = _new_figure(14.0)
        axes = fig.subplots(4, 2)
        for col, rec in enumerate((left, right)):
            k = col + 1
            name = _no_math(recorded_spec(rec).title)
            plot_paths(axes[0, col], rec)
            axes[0, col].set_title(f"(a{k}) {name}: planar paths")
            plot_errors(axes[1, col], rec, "e")
            s = summarize(rec)
            final = f"final $|e_{{ee}}|$ = {s['final_e_ee']:.3g} m, $|e_p|$ = {s['final_e_p']:.3g} m"
            axes[1, col].set_title(rf"(b{k}) position errors $e = X_d - X$; {final}")
            plot_errors(axes[2, col], rec, "edot")
            axes[2, col].set_title(rf"(c{k}) velocity errors $\dot e = \dot X_d - \dot X$")
            plot_error_norms(axes[3, col], rec)
            axes[3, col].set_title(f"(d{k}) tracking-error norms, log scale (not in the paper)")
        fig.suptitle(title, fontsize=13, fontweight="bold")
    return fig


def figure_png(fig: Figure, dpi: int = DPI, colors: int = 256) -> bytes:
    """The figure as PNG bytes (a download button, a committed figure).

    Args:
        fig: the figure.
        dpi: resolution [dots per inch].
        colors: palette size; line plots need no more than 256, which makes the file ~3x smaller
            than full RGBA. 0 keeps full colour.
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    if not colors:
        return buf.getvalue()
    from PIL import Image

    image = Image.open(io.BytesIO(buf.getvalue())).convert("RGB").quantize(colors, Image.Quantize.MEDIANCUT)
    out = io.BytesIO()
    image.save(out, format="png", optimize=True)
    return out.getvalue()


def save_png(fig: Figure, path: Path, dpi: int = DPI) -> None:
    """Write the figure as a palette PNG (see figure_png)."""
    write_bytes(path, figure_png(fig, dpi))


# -- the paper's figures and their report ------------------------------------------------------
