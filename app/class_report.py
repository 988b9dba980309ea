"""A graded class as a table (grades.csv), statistics (mean, median, pass rate per criterion) and a figure.

The CSV is the teacher's: every criterion's points and, in `lost`, each criterion that lost points
with its full reason (hidden tests' too). Rows are in the order the submissions were named.
"""

from __future__ import annotations

import csv
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from app.csv_cells import text_cell
from app.grade_jobs import GradeRow

#: Columns before and after the criteria's.
HEAD = ("id", "file", "total")
TAIL = ("lost", "wall_s")


@dataclass(frozen=True)
class CriterionStats:
    """One criterion over the class."""

    name: str
    max_score: float
    mean: float
    median: float
    pass_rate: float  #: the fraction of submissions with all of its points
    visibility: str


def lost_text(row: GradeRow) -> str:
    """Why points were lost: `criterion: reason` for each criterion short of its points, ` | ` between."""
    return " | ".join(f"{r.name}: {r.output}" for r in row.results if r.score < r.max_score)


def write_csv(out: TextIO, names: Sequence[str], rows: Sequence[GradeRow]) -> None:
    """grades.csv: id, file, total, each criterion's points, why points were lost, wall_s."""
    writer = csv.writer(out)
    writer.writerow([*HEAD, *names, *TAIL])
    for row in rows:
        points = {r.name: r.score for r in row.results}
        cells = [f"{points.get(n, 0.0):g}" for n in names]
        texts = [text_cell(t) for t in (row.id, row.file, lost_text(row))]  # students name their files
        writer.writerow([texts[0], texts[1], f"{row.total:g}", *cells, texts[2], f"{row.wall_s:.2f}"])


def criterion_stats(rows: Sequence[GradeRow]) -> list[CriterionStats]:
    """Mean, median and pass rate of each criterion (rows all graded on the same criteria)."""
    stats = []
    for i, first in enumerate(rows[0].results):
        scores = [row.results[i].score for row in rows]
        passed = sum(s == first.max_score for s in scores) / len(rows)
        mean, median = statistics.fmean(scores), statistics.median(scores)
        stats.append(CriterionStats(first.name, first.max_score, mean, median, passed, first.visibility))
    return stats


def summary(rows: Sequence[GradeRow]) -> str:
    """The printed statistics: totals, then one line per criterion."""
    full = sum(r.max_score for r in rows[0].results)
    totals = [row.total for row in rows]
    n_full = sum(t == full for t in totals)
    lines = [
        f"total: mean {statistics.fmean(totals):.3g}/{full:g}, median {statistics.median(totals):g}/{full:g}, "
        f"full marks {n_full}/{len(rows)}",
        f"{'pass rate':>9}  {'mean':>6}  {'median':>6}  criterion",
    ]
    for c in criterion_stats(rows):
        hidden = "" if c.visibility == "visible" else f"  [{c.visibility}]"
        lines.append(
            f"{100 * c.pass_rate:>7.0f} %  {c.mean:>6.3g}  {c.median:>6g}  {c.name} ({c.max_score:g} points){hidden}"
        )
    return "\n".join(lines)


def save_figure(rows: Sequence[GradeRow], title: str, path: Path) -> None:
    """The distribution of totals (left) and each criterion's pass rate (right), as PNG."""
    import matplotlib as mpl
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from app.figures import DPI, STYLE, save_png

    full = sum(r.max_score for r in rows[0].results)
    stats = criterion_stats(rows)
    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(11.0, 0.9 + max(3.6, 0.45 * len(stats))), dpi=DPI, layout="constrained")
        FigureCanvasAgg(fig)
        left, right = fig.subplots(1, 2, width_ratios=(1, 1.3))
        edges = [x - 0.5 for x in range(int(full) + 2)]
        left.hist([row.total for row in rows], bins=edges, color="#4C72B0", edgecolor="white")
        left.set_xlabel(f"total points (of {full:g})")
        left.set_ylabel("submissions")
        left.set_xlim(-0.5, full + 0.5)
        left.yaxis.get_major_locator().set_params(integer=True)
        totals = [row.total for row in rows]
        left.axvline(statistics.fmean(totals), color="#C44E52", ls="--", label=f"mean {statistics.fmean(totals):.3g}")
        left.axvline(statistics.median(totals), color="#333333", ls=":", label=f"median {statistics.median(totals):g}")
        left.legend(fontsize=8.5)
        left.set_title("totals", fontsize=10)
        names = [_short(c.name) + ("" if c.visibility == "visible" else " (hidden)") for c in stats]
        rates = [100 * c.pass_rate for c in stats]
        y = list(range(len(stats)))[::-1]
        right.barh(y, rates, color="#55A868")
        right.set_yticks(y, names, fontsize=8)
        right.set_xlim(0, 100)
        right.set_xlabel("pass rate [% of submissions with the criterion's points]")
        right.set_title("each criterion", fontsize=10)
        for yi, rate in zip(y, rates, strict=True):
            right.text(min(rate + 1, 88), yi, f"{rate:.0f} %", va="center", fontsize=8)
        fig.suptitle(f"{title}\n{len(rows)} submissions", fontsize=10.5)
    save_png(fig, path)


def _short(name: str, width: int = 48) -> str:
    return name if len(name) <= width else name[: width - 1] + "…"
