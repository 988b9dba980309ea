"""The sweep's results table: a CSV with a `# sweep:` line (the whole sweep, to reproduce it), one row per run.

Columns: one per varied name (its value as given), then RESULT_COLUMNS. Rows are written in point
order as soon as every earlier row is in, so the file is usable while a sweep runs and after Ctrl-C.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from app.sim.sweep import SweepRow
from app.sim.sweep_metrics import METRICS

RESULT_COLUMNS: tuple[str, ...] = ("status", *METRICS, "converged", "wall_s", "worker")
SWEEP_PREFIX = "# sweep: "
SCENARIO_PREFIX = "# scenario: "  #: the base scenario, as in a run's CSV


def _cell(value: Any) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.10g}"
    return str(value)


def row_cells(row: SweepRow, names: tuple[str, ...]) -> list[str]:
    """The CSV cells of one row (empty: undefined, e.g. F_hat never settled or the run failed)."""
    results = {"status": row.status, **row.metrics, "wall_s": round(row.wall_s, 4), "worker": row.worker}
    return [row.point.get(n, "") for n in names] + [_cell(results.get(c)) for c in RESULT_COLUMNS]


class SweepWriter:
    """Writes rows in point order (0, 1, 2, …) as they become contiguous; close() writes the rest."""

    def __init__(self, out: TextIO, names: tuple[str, ...], sweep: dict[str, Any]) -> None:
        self.names = names
        self._fh = out
        self._fh.write("# mm-lab sweep; one row per run; SI units; empty cell: undefined\n")
        self._fh.write(SWEEP_PREFIX + json.dumps(sweep, sort_keys=True) + "\n")
        if "scenario" in sweep:  # so `mm-lab run --from` / `mm-lab sweep --from` this file gets the base
            self._fh.write(SCENARIO_PREFIX + json.dumps(sweep["scenario"], sort_keys=True) + "\n")
        self._csv = csv.writer(self._fh, lineterminator="\n")
        self._csv.writerow([*names, *RESULT_COLUMNS])
        self._pending: dict[int, SweepRow] = {}
        self._next = 0

    def add(self, row: SweepRow) -> None:
        """Take one row; write it (and any rows it unblocks) once every earlier row is written."""
        self._pending[row.index] = row
        while self._next in self._pending:
            self._csv.writerow(row_cells(self._pending.pop(self._next), self.names))
            self._next += 1
        self._fh.flush()

    def close(self) -> None:
        """Write the rows still waiting for an earlier one (a sweep cut short), in order."""
        for index in sorted(self._pending):
            self._csv.writerow(row_cells(self._pending[index], self.names))
        self._pending.clear()
        self._fh.flush()


@dataclass(frozen=True)
class SweepTable:
    """A results file read back: the sweep's description, the varied names, the rows as text."""

    sweep: dict[str, Any]
    names: tuple[str, ...]
    rows: list[dict[str, str]]

    def number(self, row: dict[str, str], column: str) -> float:
        """A numeric cell (converged as 0/1); NaN when empty."""
        text = row[column]
        if text in ("true", "false"):
            return float(text == "true")
        return float(text) if text else math.nan


def read_sweep(path: str | Path) -> SweepTable:
    """Load a table written by SweepWriter."""
    lines = Path(path).read_text().splitlines()
    sweep: dict[str, Any] = {}
    body = []
    for line in lines:
        if line.startswith(SWEEP_PREFIX):
            sweep = json.loads(line[len(SWEEP_PREFIX) :])
        elif not line.startswith("#"):
            body.append(line)
    reader = csv.DictReader(body)
    header = tuple(reader.fieldnames or ())
    if header[-len(RESULT_COLUMNS) :] != RESULT_COLUMNS:
        raise ValueError(f"{path} is not an mm-lab sweep table (unexpected header)")
    return SweepTable(sweep, header[: -len(RESULT_COLUMNS)], list(reader))


def table_of(rows: list[SweepRow], names: tuple[str, ...], sweep: dict[str, Any]) -> SweepTable:
    """The table of rows in memory, as read_sweep would return it from their file."""
    header = [*names, *RESULT_COLUMNS]
    return SweepTable(sweep, names, [dict(zip(header, row_cells(r, names), strict=True)) for r in rows])
