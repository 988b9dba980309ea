"""Sweep throughput: runs per second for 10 s runs (the paper's scenario, Theorem 3) on each engine.

Engines: this process (serial), 1 and 2 local worker processes (`--workers`), and a Dask cluster of
2 worker processes on loopback (tests/dask_cluster.py). Each engine is started and warmed (every
worker has loaded the compiled kernels) before the clock starts; its start-up is printed apart.

Run: flock /tmp/mmlab-heavy.lock env PYTHONPATH=. python benchmarks/bench_sweep.py [--runs 24]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from app.sim.scenario import Scenario
from app.sim.sweep import Engine, SweepTask, run_sweep
from app.sim.sweep_engines import DaskEngine, LocalEngine, SerialEngine

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from dask_cluster import local_cluster  # noqa: E402
from machine import print_machine  # noqa: E402

DURATION = 10.0  #: simulated seconds per run


def tasks(n: int) -> list[SweepTask]:
    """n runs of the paper's scenario, K varied a little so no two are the same run."""
    return [SweepTask(i, {"k": str(90 + i)}, Scenario(K=(90.0 + i,), duration=DURATION)) for i in range(n)]


def measure(label: str, engine: Engine, n: int) -> str:
    """One table row: runs/s over n warmed runs, and the start-up (processes, kernels) apart."""
    t0 = time.perf_counter()
    with engine:
        warm = [SweepTask(i, {}, Scenario(duration=0.01)) for i in range(4)]
        run_sweep(warm, engine)  # every worker is up and has its kernels
        startup = time.perf_counter() - t0
        t1 = time.perf_counter()
        result = run_sweep(tasks(n), engine)
        wall = time.perf_counter() - t1
    assert all(r.status == "ok" for r in result.rows)
    workers = len({r.worker for r in result.rows})
    return f"| {label} | {n / wall:.2f} | {wall / n * 1e3:.0f} | {workers} | {startup:.1f} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=24, help="runs per engine (default 24)")
    args = parser.parse_args()
    print_machine()
    print(f"load average before: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}; cores: {os.cpu_count()}")
    print(f"{args.runs} runs of {DURATION:g} s (adaptive, constant force) per engine\n")
    print("| engine | runs/s | ms per run | workers used | start-up [s] |")
    print("|---|---|---|---|---|")
    print(measure("this process (--workers 1)", SerialEngine(), args.runs), flush=True)
    print(measure("1 local process", LocalEngine(1), args.runs), flush=True)
    print(measure("2 local processes (--workers 2)", LocalEngine(2), args.runs), flush=True)
    t0 = time.perf_counter()
    with local_cluster(2) as address:
        up = time.perf_counter() - t0
        print(measure("Dask, 2 worker processes (--dask)", DaskEngine(address), args.runs), flush=True)
    print(f"\n(the Dask cluster itself took {up:.1f} s to start: scheduler and 2 workers)")
    print(f"\nload average after: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}")


if __name__ == "__main__":
    main()
