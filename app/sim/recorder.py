"""Recorder: every signal of a run at the log rate, with CSV and summary writers."""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.atomic import atomic_open
from app.control.controllers import ControllerSpec
from app.sim.closed_loop import OUTPUT_COLUMNS

COLUMNS: tuple[str, ...] = ("t", *OUTPUT_COLUMNS)
COLUMN_INDEX: dict[str, int] = {name: i for i, name in enumerate(COLUMNS)}
#: What the robot and its paths are drawn from (pose, points, the desired paths the camera follows):
#: a row with any of these not finite (a diverged run's last rows) cannot be shown.
DRAWN_COLUMNS: tuple[str, ...] = (
    *("x_c", "y_c", "phi", "theta_r", "theta_l", "theta_1", "theta_2"),
    *("x_ee", "y_ee", "x_p", "y_p", "x_ee_d", "y_ee_d", "x_p_d", "y_p_d"),
)
#: Row times are step counts x dt; a time within this of a row's [s] is that row's.
TIME_TOL = 1e-9


class Recorder:
    """Rows of COLUMNS; thread-safe appends and reads (the live app reads while the sim writes).

    With max_rows set it is a rolling log that always holds the newest max_rows rows at least:
    the buffer grows to 2 max_rows, and when full its oldest max_rows rows are dropped at once
    (one copy per max_rows appends, so an append stays O(1) amortized and reads stay contiguous).
    """

    def __init__(self, max_rows: int | None = None) -> None:
        self._lock = threading.Lock()
        self._max_rows = max_rows
        self._capacity = None if max_rows is None else max(2 * int(max_rows), 2)
        self._data = np.empty((min(1024, self._capacity or 1024), len(COLUMNS)))
        self._n = 0
        self.dropped = 0  #: rows dropped from the front (rolling logs only)

    @property
    def max_rows(self) -> int | None:
        """The rolling log's size, or None (keeps every row)."""
        return self._max_rows

    @property
    def nbytes(self) -> int:
        """Memory held by the rows' buffer [bytes] (at most 2 max_rows rows of float64)."""
        return int(self._data.nbytes)

    def clear(self) -> None:
        """Forget every row."""
        with self._lock:
            self._n = 0
            self.dropped = 0

    def _make_room(self) -> None:
        """Grow the full buffer, or drop its oldest rows down to max_rows (lock held)."""
        if self._capacity is not None and self._n >= self._capacity:
            keep = int(self._max_rows or 1)
            self._data[:keep] = self._data[self._n - keep : self._n]
            self.dropped += self._n - keep
            self._n = keep
            return
        size = 2 * self._data.shape[0] if self._capacity is None else min(2 * self._data.shape[0], self._capacity)
        grown = np.empty((size, len(COLUMNS)))
        grown[: self._n] = self._data[: self._n]
        self._data = grown

    def append(self, t: float, outputs: np.ndarray) -> None:
        """Add one row at time t."""
        with self._lock:
            if self._n == self._data.shape[0]:
                self._make_room()
            self._data[self._n, 0] = t
            self._data[self._n, 1:] = outputs
            self._n += 1

    def extend(self, rows: np.ndarray) -> None:
        """Add whole rows (n, len(COLUMNS)) in time order."""
        rows = np.asarray(rows, dtype=float).reshape(-1, len(COLUMNS))
        if self._capacity is not None:  # a rolling log drops as it goes
            for row in rows:
                self.append(float(row[0]), row[1:])
            return
        with self._lock:
            need = self._n + rows.shape[0]
            if need > self._data.shape[0]:
                grown = np.empty((max(need, 2 * self._data.shape[0]), len(COLUMNS)))
                grown[: self._n] = self._data[: self._n]
                self._data = grown
            self._data[self._n : need] = rows
            self._n = need

    def truncate_after(self, t: float) -> np.ndarray:
        """Drop the rows later than t; returns them (a copy)."""
        with self._lock:
            end = int(np.searchsorted(self._data[: self._n, 0], t, side="right"))
            cut = self._data[end : self._n].copy()
            self._n = end
            return cut

    def __len__(self) -> int:
        return self._n

    def array(self) -> np.ndarray:
        """A copy of all rows (n, len(COLUMNS))."""
        with self._lock:
            return self._data[: self._n].copy()

    def window(self, seconds: float, until: float | None = None) -> np.ndarray:
        """A copy of the rows of the `seconds` of simulated time up to `until` (default: the newest row)."""
        with self._lock:
            if self._n == 0:
                return self._data[:0].copy()
            t = self._data[: self._n, 0]
            end = self._n if until is None else max(1, int(np.searchsorted(t, until + TIME_TOL, side="right")))
            start = int(np.searchsorted(t[:end], t[end - 1] - seconds))
            return self._data[start:end].copy()

    def at(self, t: float) -> np.ndarray | None:
        """The row recorded at time t or last before it (the oldest row for an earlier t), or None."""
        with self._lock:
            if self._n == 0:
                return None
            i = int(np.searchsorted(self._data[: self._n, 0], t + TIME_TOL, side="right")) - 1
            return self._data[max(i, 0)].copy()

    def span(self) -> tuple[float, float] | None:
        """(oldest, newest) row times [s], or None while empty."""
        with self._lock:
            return None if self._n == 0 else (float(self._data[0, 0]), float(self._data[self._n - 1, 0]))

    def last(self) -> np.ndarray | None:
        """The newest row, or None."""
        with self._lock:
            return self._data[self._n - 1].copy() if self._n else None


@dataclass(frozen=True)
class Recording:
    """A finished (or stopped) run: the rows, the scenario that made them, and how it ended."""

    data: np.ndarray
    scenario: dict[str, Any]
    status: str
    message: str
    #: the plant's true Psi (m_c, m_w, m_1, m_2, I_c, I_w, I_1, I_2) as simulated, so a figure of a
    #: run on another URDF (serve --urdf) compares Psi_hat with that robot's, not the shipped one's
    psi_true: tuple[float, ...] | None = None
    spec: ControllerSpec | None = None  #: the controller that ran (None: read from a file; see scenario)

    def column(self, name: str) -> np.ndarray:
        """One signal by its CSV name."""
        return self.data[:, COLUMN_INDEX[name]]

    def columns(self, *names: str) -> np.ndarray:
        """Several signals (n, len(names))."""
        return self.data[:, [COLUMN_INDEX[n] for n in names]]

    def write_csv(self, path: str | Path) -> None:
        """CSV with '# scenario: {json}' and '# status: ...' comment lines above the header."""
        path = Path(path)
        header = ",".join(COLUMNS)
        comments = [
            f"# mm-lab recording; SI units; rows every {self.scenario.get('log_dt', '?')} s",
            "# scenario: " + json.dumps(self.scenario, sort_keys=True),
            f"# status: {self.status}: {self.message}",
        ]
        if self.psi_true is not None:
            comments.insert(2, "# plant: " + json.dumps({"psi": list(self.psi_true)}))
        if self.spec is not None and self.spec.from_file:
            comments.insert(2, f"# controller: {json.dumps(self.spec.title)} from {self.spec.name}")
        with atomic_open(path) as fh:
            fh.write("\n".join(comments) + "\n" + header + "\n")
            np.savetxt(fh, self.data, delimiter=",", fmt="%.10g")


def read_csv(path: str | Path) -> Recording:
    """Load a CSV written by Recording.write_csv (its scenario comes along)."""
    path = Path(path)
    scenario: dict[str, Any] = {}
    status, message = "unknown", ""
    psi_true: tuple[float, ...] | None = None
    with path.open() as fh:
        lines = fh.readlines()
    n_comments = 0
    for line in lines:
        if not line.startswith("#"):
            break
        n_comments += 1
        if line.startswith("# scenario: "):
            scenario = json.loads(line[len("# scenario: ") :])
        elif line.startswith("# plant: "):
            psi_true = tuple(float(v) for v in json.loads(line[len("# plant: ") :])["psi"])
        elif line.startswith("# status: "):
            status, _, message = line[len("# status: ") :].strip().partition(": ")
    header = lines[n_comments].strip().split(",")
    data = np.loadtxt(lines[n_comments + 1 :], delimiter=",", ndmin=2)
    if tuple(header[: len(COLUMNS)]) != COLUMNS:
        raise ValueError(f"{path} is not an mm-lab recording (unexpected header)")
    return Recording(data[:, : len(COLUMNS)], scenario, status, message, psi_true)
