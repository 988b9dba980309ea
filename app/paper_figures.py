"""The paper's Figs. 3-9 redrawn from fresh mm-lab runs, and report.md with every run's numbers.

`write_paper_figures` runs the eight section-5 scenarios once each (Fig. 3 compares two
controllers, Figs. 4-9 show one each), draws fig3.png ... fig9.png with `app.figures` and writes
report.md with the numbers of `app.sim.claims.summarize` for every run (`mm-lab figures`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from app.atomic import write_text
from app.control.controllers import controller_spec
from app.figures import comparison_figure, figure_for_recording, force_description, save_png, true_psi
from app.model.parameters import PSI_NAMES, PSI_UNITS
from app.sim.claims import summarize
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation


@dataclass(frozen=True)
class PaperFigure:
    """One of the paper's figures: its number, what it shows and the runs that feed it."""

    number: int
    title: str  #: what the figure shows (the force is appended from the scenario)
    runs: tuple[tuple[str, str], ...]  #: (controller, force) per run; Fig. 3 has two
    caption: str  #: the paper's caption

    @property
    def filename(self) -> str:
        """'fig3.png'."""
        return f"fig{self.number}.png"


_TH2 = "Performances of the trajectory tracking controller based on force estimation under a"
_TH3 = "Performances of the trajectory tracking controller based on force and parameter estimation under a"
PAPER_FIGURES: tuple[PaperFigure, ...] = (
    PaperFigure(
        3,
        "Without force compensation (a1-c1) vs with force measurement (a2-c2)",
        (("none", "constant"), ("measured", "constant")),
        "Comparison of performance tracking under a constant external force disturbance: without force "
        "compensation (a1, b1 and c1) and with force measurement (a2, b2 and c2)",
    ),
    PaperFigure(
        4, "Force estimation (Theorem 2)", (("estimated", "constant"),), f"{_TH2} constant external force disturbance"
    ),
    PaperFigure(
        5, "Force estimation (Theorem 2)", (("estimated", "sine"),), f"{_TH2} sinusoidal external force disturbance"
    ),
    PaperFigure(
        6, "Force estimation (Theorem 2)", (("estimated", "square"),), f"{_TH2} square external force disturbance"
    ),
    PaperFigure(
        7,
        "Force and parameter estimation (Theorem 3)",
        (("adaptive", "constant"),),
        f"{_TH3} constant external force disturbance",
    ),
    PaperFigure(
        8,
        "Force and parameter estimation (Theorem 3)",
        (("adaptive", "sine"),),
        f"{_TH3} sinusoidal external force disturbance",
    ),
    PaperFigure(
        9,
        "Force and parameter estimation (Theorem 3)",
        (("adaptive", "square"),),
        f"{_TH3} square external force disturbance",
    ),
)


@dataclass(frozen=True)
class FigureReport:
    """What write_paper_figures wrote."""

    figures: list[Path]  #: fig3.png ... fig9.png
    markdown: Path  #: report.md with each figure's measured numbers


def paper_scenario(controller: str, force: str, duration: float = 30.0) -> Scenario:
    """The section-5 scenario with this controller and force (everything else the paper's)."""
    return Scenario(controller=controller, force=force, duration=duration)


def draw_paper_figure(spec: PaperFigure, recs: Sequence[Recording]) -> Figure:
    """Fig. N from its runs (two for Fig. 3, one otherwise)."""
    title = f"Fig. {spec.number} — {spec.title}"
    if len(recs) == 2:
        return comparison_figure(recs[0], recs[1], f"{title}: {force_description(recs[0].scenario)}")
    return figure_for_recording(recs[0], f"{title}: {force_description(recs[0].scenario)}")


def write_paper_figures(out_dir: Path, duration: float = 30.0) -> FigureReport:
    """Run the section-5 scenarios once each, write fig3.png ... fig9.png and report.md.

    Args:
        out_dir: folder to write into (created if missing).
        duration: simulated time of every run [s] (the paper's is 30 s).

    Returns:
        The paths written.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    sections: list[str] = []
    for spec in PAPER_FIGURES:
        recs = [Simulation(paper_scenario(c, f, duration)).run() for c, f in spec.runs]
        path = out_dir / spec.filename
        save_png(draw_paper_figure(spec, recs), path)
        written.append(path)
        sections.append(report_section(spec, recs))
    markdown = out_dir / "report.md"
    write_text(markdown, _report_header(duration) + "\n".join(sections))
    return FigureReport(figures=written, markdown=markdown)


def _report_header(duration: float) -> str:
    sc = paper_scenario("adaptive", "constant", duration)
    return (
        "# The paper's Figs. 3-9, regenerated by mm-lab\n\n"
        f"Every run: section 5 of the paper, {duration:g} s, RK4 at dt = {sc.dt * 1e3:g} ms, "
        f"Λ = {sc.lam[0]:g}, K = {sc.K[0]:g}, K_f = {sc.Kf[0]:g}, K_u = {sc.Ku[0]:g}, "
        "q(0) = [0, 0, π/2, 0, 0, π/4, −π/4], F̂(0) = 0, Ψ̂(0) = 0. The paper does not state its "
        f"time-varying forces; mm-lab uses F_0 sin(2πt/P) and ±F_0 by half period, F_0 = "
        f"[{sc.force_x:g}, {sc.force_y:g}] N, P = {sc.force_period:g} s. Numbers are "
        "`app.sim.claims.summarize` of the very run drawn; |·| is the Euclidean norm, 'final' the "
        "last logged sample, RMS over the whole run. Regenerate with `mm-lab figures --out DIR`.\n\n"
    )


def _num(value: float) -> str:
    return f"{value:.4g}"


#: (label, summarize key) of the scalar rows of each figure's table.
REPORT_ROWS: tuple[tuple[str, str], ...] = (
    ("final \\|e_ee\\| [m]", "final_e_ee"),
    ("final \\|e_p\\| [m]", "final_e_p"),
    ("RMS \\|e_ee\\| [m]", "rms_e_ee"),
    ("RMS \\|e_p\\| [m]", "rms_e_p"),
    ("max \\|e_ee\\| [m]", "max_e_ee"),
    ("final \\|F − F̂\\| [N]", "final_force_error"),
    ("RMS \\|F − F̂\\| [N]", "rms_force_error"),
    ("min \\|sin θ_2\\|", "min_abs_sin_theta_2"),
)


def report_section(spec: PaperFigure, recs: Sequence[Recording]) -> str:
    """Fig. N's markdown: the image, then a table of summarize() per run and, if adapted, Psi_hat."""
    sums = [summarize(r) for r in recs]
    head = " | ".join(f"{r.scenario['controller']}, {r.scenario['force']}" for r in recs)
    lines = [f"## Fig. {spec.number} — {spec.title}: {force_description(recs[0].scenario)}", ""]
    lines += [f"Paper's caption: *{spec.caption}.*", "", f"![Fig. {spec.number}]({spec.filename})", ""]
    lines += [f"| quantity | {head} |", "|---" * (len(recs) + 1) + "|"]
    lines.append("| status | " + " | ".join(f"{s['status']} ({s['message']})" for s in sums) + " |")
    lines += ["| " + label + " | " + " | ".join(_num(s[key]) for s in sums) + " |" for label, key in REPORT_ROWS]
    lines.append("| final F̂ [N] | " + " | ".join(", ".join(_num(v) for v in s["final_f_hat"]) for s in sums) + " |")
    lines.append(
        "| max \\|τ\\| r, l, 1, 2 [N m] | "
        + " | ".join(", ".join(_num(v) for v in s["max_abs_tau"]) for s in sums)
        + " |"
    )
    lines.append("")
    for rec, s in zip(recs, sums, strict=True):
        lines += _psi_table(rec, s)
    return "\n".join(lines) + "\n"


def _psi_table(rec: Recording, s: dict[str, Any]) -> list[str]:
    if not controller_spec(rec.scenario["controller"]).adapts_parameters:
        return []
    lines = ["| parameter | final Ψ̂ | true Ψ |", "|---|---|---|"]
    for name, unit, value in zip(PSI_NAMES, PSI_UNITS, true_psi(rec), strict=True):
        lines.append(f"| {name} [{unit}] | {_num(s['final_psi_hat'][name])} | {_num(value)} |")
    return [*lines, ""]
