"""The class view's texts and data: a seat's table row, the class table and its sorts, the chart, the runs' zip.

Pure functions of the class roll's rows and records (app.ui.modes.class_roll); `ClassView`
(app.ui.modes.class_view) shows them. Every text a student could have set goes through
`app.ui.literal`.
"""

from __future__ import annotations

import io
import math
import zipfile
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from app.ui.literal import literal
from app.ui.modes.class_roll import SeatRow

#: The class chart's log axis [mm]: ‖e_ee‖ is clamped into it (a diverged run sits on the top edge).
CHART_RANGE = (1e-2, 1e3)
#: Longest stop reason the table shows [characters] (the class table's CSV has it whole).
REASON_MAX = 90
#: How the table can be sorted: label -> key of a row.
SORTS: dict[str, Callable[[SeatRow], Any]] = {
    "seat": lambda r: r.number,
    "name": lambda r: r.name.lower(),
    "state (stopped first)": lambda r: (not r.stopped, r.state != "paused", r.number),
    "‖e_ee‖ (largest first)": lambda r: -r.e_ee_max if math.isfinite(r.e_ee_max) else -math.inf,
    "idle (longest first)": lambda r: -r.idle,
    "lesson": lambda r: (r.lesson, r.number),
}


def _mm(value: float) -> str:
    return "diverged" if not math.isfinite(value) else f"{1000 * value:.1f}"


def row_markdown(r: SeatRow) -> str:
    """One table row; every text a student could have set (name, reason, file name) through `literal`."""
    stopped = r.stopped
    mark = "**■** " if stopped else ""
    state = f"**■ {r.state}**" if stopped else r.state
    if r.reason:
        reason = r.reason if len(r.reason) <= REASON_MAX else r.reason[: REASON_MAX - 1] + "…"
        state += f" · {literal(reason)}"
    controller = literal(r.controller) + (f" · {literal(r.changed)}" if r.changed else "")
    score = "" if r.score is None else f"{r.score:.0f}"
    if r.best_score is not None:
        score += f" (best {r.best_score:.0f})"
    cells = [
        f"{mark}{r.number}",
        literal(r.name),
        r.lesson or "–",
        controller,
        state,
        f"{r.t:.1f}",
        f"{r.rtf:.2f}",
        f"{_mm(r.e_ee)} / {_mm(r.e_ee_max)}",
        "diverged" if not math.isfinite(r.f_error) else f"{r.f_error:.2f}",
        score or "–",
        f"{r.idle:.0f}",
    ]
    return "| " + " | ".join(cells) + " |"


TABLE_HEAD = (
    "| # | name | lesson | controller | state | t [s] | RTF | ‖e_ee‖ [mm] now / 5 s max | ‖F − F̂‖ [N] "
    "| score | idle [s] |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|"
)


def summary_markdown(rows: Sequence[SeatRow], waiting: int) -> str:
    """The line above the table: how many run, are paused, stopped, wait in line."""
    running = sum(r.state == "running" for r in rows)
    paused = sum(r.state == "paused" for r in rows)
    stopped = sum(r.stopped for r in rows)
    alert = " ■" if stopped else ""
    return (
        f"**{len(rows)} seat{'s' if len(rows) != 1 else ''}** · {running} running · {paused} paused · "
        f"**{stopped} stopped**{alert} · {waiting} waiting in line"
    )


def table_markdown(rows: Sequence[SeatRow], sort: str) -> str:
    """The class table, sorted by `sort` (a key of SORTS)."""
    ordered = sorted(rows, key=SORTS.get(sort, SORTS["seat"]))
    if not ordered:
        return "No student is connected yet."
    return "\n".join([TABLE_HEAD, *map(row_markdown, ordered)])


def chart_data(histories: Sequence[Sequence[tuple[float, float]]], now: float) -> tuple[np.ndarray, ...]:
    """(seconds ago, ‖e_ee‖ of each seat) over the samples every seat has (one sampler per process, 4 Hz:
    the i-th last samples of two seats are at most a sampling period apart)."""
    samples = [list(h) for h in histories]
    n = min((len(s) for s in samples), default=0)
    if n < 2:
        return (np.zeros(2), *[np.full(2, CHART_RANGE[0]) for _ in range(max(1, len(histories)))])
    x = np.array([t for t, _ in samples[0][-n:]]) - now
    ys = [np.clip(np.nan_to_num([1e3 * e for _, e in s[-n:]], nan=CHART_RANGE[1]), *CHART_RANGE) for s in samples]
    return (x, *ys)


def zip_files(files: Sequence[tuple[str, bytes]]) -> bytes:
    """The seats' recordings (named by seat number: app.ui.hall.room.seat_file) in one zip."""
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in files:
            archive.writestr(name, data)
    return out.getvalue()
