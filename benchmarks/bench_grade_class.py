"""Class grading throughput: grades per minute of lesson 5's exercise at 1 and 2 local workers.

A class of N submissions (the Theorem 2 solution and the flipped estimator sign, alternating, each
its own file) is graded as `mm-lab grade FOLDER --workers W` grades it: one `grade_job` per
submission on `LocalEngine(W)`, every run of the file supervised. Each engine is started and warmed
(kernels, the supervised workers' forkserver) before the clock starts; its start-up is printed apart.

Run: flock /tmp/mmlab-heavy.lock env PYTHONPATH=. python benchmarks/bench_grade_class.py [--submissions 16]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from machine import print_machine  # benchmarks/ is the script's own folder

from app.grade_jobs import GradeJob, GradeRow, grade_job, prepare_worker
from app.sim.sweep_engines import LocalEngine

ROOT = Path(__file__).resolve().parents[1]
SOLUTION = (ROOT / "lessons" / "exercises" / "solutions" / "05_force_estimation.py").read_text()
ESTIMATOR = "F_hat_dot = -(obs.E_x.T @ s) / obs.Kf"


def make_class(folder: Path, n: int) -> list[GradeJob]:
    """n submissions in folder: the solution and the flipped sign, alternating."""
    jobs = []
    for i in range(n):
        path = folder / f"student_{i:03d}.py"
        path.write_text(SOLUTION if i % 2 == 0 else SOLUTION.replace(ESTIMATOR, ESTIMATOR.replace("-(", "(")))
        jobs.append(GradeJob(i, path.stem, str(path), "", "5", None, 2.0, 1024.0, 300.0))
    return jobs


def measure(workers: int, jobs: list[GradeJob]) -> tuple[str, float]:
    """One table row and the grades per minute."""
    t0 = time.perf_counter()
    with LocalEngine(workers, prepare_worker) as engine:
        startup = time.perf_counter() - t0
        t1 = time.perf_counter()
        rows = [row for _, row in engine.imap(grade_job, jobs)]
        wall = time.perf_counter() - t1
    assert all(isinstance(r, GradeRow) for r in rows), rows
    totals = sorted({r.total for r in rows if isinstance(r, GradeRow)})
    assert totals == [1.0, 10.0], totals
    rate = 60 * len(jobs) / wall
    load = os.getloadavg()[0]  # other work on the same cores: with load >= cores, more workers cannot help
    return f"| {workers} | {rate:.1f} | {wall / len(jobs):.2f} | {startup:.1f} | {load:.1f} |", rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--submissions", type=int, default=16, help="submissions per engine (default 16)")
    args = parser.parse_args()
    print_machine()
    print(f"load average before: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}; cores: {os.cpu_count()}")
    print(f"{args.submissions} submissions of lesson 5 (half full marks, half 1/10) per engine\n")
    print("| workers | grades per minute | s per grade | start-up [s] | load average after |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        jobs = make_class(Path(tmp), args.submissions)
        rates = []
        for workers in (1, 2):
            line, rate = measure(workers, jobs)
            rates.append(rate)
            print(line, flush=True)
    print(f"\nspeed-up from 1 to 2 workers: {rates[1] / rates[0]:.2f}x")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
