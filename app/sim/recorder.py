"""Recorder: every signal of a run at the log rate, with CSV and summary writers."""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.control.controllers import ControllerSpec
from app.sim.closed_loop import OUTPUT_COLUMNS

COLUMNS: tuple[str, ...] = ("t", *OUTPUT_COLUMNS)
COLUMN_INDEX: dict[str, int] = {name: i for i, name in enumerate(COLUMNS)}


class Recorder:
    """Rows of COLUMNS; thread-safe appends and reads (the live app reads while the sim writes).

    With max_rows set, the oldest rows are dropped once the buffer is full (a rolling log).
    """

    def __init__(self, max_rows: int | None = None) -> None:
        self._lock = threading.Lock()
        self._max_rows = max_rows
        self._data = np.empty((1024, len(COLUMNS)))
        self._n = 0
        self.dropped = 0  #: rows dropped from the front (rolling logs only)

    @property
    def max_rows(self) -> int | None:
        """The rolling log's size, or None (keeps every row)."""
        return self._max_rows

    def clear(self) -> None:
        """Forget every row."""
        with self._lock:
            self._n = 0
            self.dropped = 0

    def append(self, t: float, outputs: np.ndarray) -> None:
        """Add one row at time t."""
        with self._lock:
            if self._n == self._data.shape[0]:
                if self._max_rows is not None and self._n >= self._max_rows:
                    keep = self._n // 2
                    self._data[:keep] = self._data[self._n - keep : self._n]
                    self.dropped += self._n - keep
                    self._n = keep
                else:
                    grown = np.empty((2 * self._data.shape[0], len(COLUMNS)))
                    grown[: self._n] = self._data[: self._n]
                    self._data = grown
            self._data[self._n, 0] = t
            self._data[self._n, 1:] = outputs
            self._n += 1

    def __len__(self) -> int:
        return self._n

    def array(self) -> np.ndarray:
        """A copy of all rows (n, len(COLUMNS))."""
        with self._lock:
            return self._data[: self._n].copy()

    def window(self, seconds: float) -> np.ndarray:
        """A copy of the rows of the last `seconds` of simulated time."""
        with self._lock:
            if self._n == 0:
                return self._data[:0].copy()
            t = self._data[: self._n, 0]
            start = int(np.searchsorted(t, t[-1] - seconds))
            return self._data[start : self._n].copy()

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
        with path.open("w") as fh:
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
