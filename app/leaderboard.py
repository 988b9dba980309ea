"""A leaderboard: every submission run on the same scenarios, ranked by a sweep metric.

`run_entry` (a job for the sweeps' engines, as `grade_job`) runs one submission's file, supervised,
on each scenario and measures it as a sweep row (`app.sim.sweep_metrics`). `ranked` orders the
entries: every one that completes all scenarios above every one that stops early (more completed
runs first), then the mean of the metric, then the mean of the second metric, then the id.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from app.sim.recorder import Recording

#: Metrics a leaderboard ranks by, lower is better.
RANK_METRICS = ("e_ee_rms", "e_ee_final", "e_ee_max_tail", "f_err_final", "f_settle")


@dataclass(frozen=True)
class LeaderJob:
    """One submission and the scenarios (as dicts) every submission runs."""

    index: int
    id: str
    path: str | None
    problem: str  #: why there is no file
    scenarios: tuple[dict[str, Any], ...]
    call_seconds: float
    memory_mb: float
    keep: bool = False  #: send the first scenario's recording back (the page's replays)


@dataclass(frozen=True)
class Entry:
    """One submission's runs: the metrics of each completed scenario, and why the others are missing."""

    index: int
    id: str
    file: str
    metrics: tuple[dict[str, Any] | None, ...]  #: per scenario; None: the run stopped early
    reason: str  #: the first run that stopped early, why ("" if every run completed)
    wall_s: float
    recording: Recording | None = None  #: the first scenario's run (LeaderJob.keep)

    @property
    def completed(self) -> int:
        """Scenarios run to the end."""
        return sum(m is not None for m in self.metrics)

    def mean(self, metric: str) -> float:
        """The metric's mean over the scenarios (inf if any run stopped early or has no value)."""
        values = [None if m is None else m.get(metric) for m in self.metrics]
        if not values or any(v is None or not math.isfinite(float(v)) for v in values):
            return math.inf
        return statistics.fmean(float(v) for v in values if v is not None)


def run_entry(job: LeaderJob) -> Entry:
    """Run one submission on every scenario (supervised); a failure is an entry with why, never raised."""
    from app.control.student import ControllerFileError, describe
    from app.grade_jobs import prepare_worker
    from app.sim.controller_files import trust
    from app.sim.scenario import Scenario
    from app.sim.simulation import Simulation
    from app.sim.supervisor import Supervision
    from app.sim.sweep_metrics import Tolerances, run_metrics

    t0 = time.perf_counter()
    none: tuple[dict[str, Any] | None, ...] = (None,) * len(job.scenarios)
    if job.path is None:
        return Entry(job.index, job.id, "", none, job.problem, 0.0)
    limits = Supervision(call_seconds=job.call_seconds, memory_mb=job.memory_mb)
    metrics: list[dict[str, Any] | None] = []
    reason = ""
    first: Recording | None = None
    try:
        prepare_worker()
        file = trust(job.path)  # the command line named it
        file.loaded()
        for d in job.scenarios:
            sim = Simulation(Scenario.from_dict({**d, "controller": job.path}), controller=file, supervision=limits)
            try:
                rec = sim.run()
            finally:
                sim.close()
            first = first or (rec if job.keep else None)
            if rec.status == "ok":
                metrics.append(run_metrics(rec, Tolerances()))
            else:
                metrics.append(None)
                reason = reason or f"{rec.status}: {rec.message}"
    except ControllerFileError as exc:
        return Entry(job.index, job.id, job.path, none, f"does not load: {exc}", time.perf_counter() - t0)
    except Exception as exc:  # the file's failures are its runs' statuses already; this is any other
        reason = f"not run: {describe(exc)}"
    metrics += [None] * (len(job.scenarios) - len(metrics))
    return Entry(job.index, job.id, job.path, tuple(metrics), reason, time.perf_counter() - t0, first)


def ranked(entries: Sequence[Entry], metric: str, tie: str) -> list[Entry]:
    """Best first: all runs completed above any stopped early, then the metric's mean, the tie metric's, the id."""
    return sorted(entries, key=lambda e: (-e.completed, e.mean(metric), e.mean(tie), e.id))
