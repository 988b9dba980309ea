"""Benchmark the closed loop: us per RK4 step, real-time factor per controller, a 30 s paper run.

Run: python benchmarks/bench_closed_loop.py [--repeats 7]
Prints medians of repeated runs in one process; the pinocchio reference loop is timed on fewer steps.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

import numpy as np
from machine import print_machine  # benchmarks/ is the script's own folder

from app.sim.reference_loop import ReferenceLoop
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation

CONTROLLERS = ("none", "measured", "estimated", "adaptive")


def kernel_step_us(controller: str, repeats: int, n: int = 2000) -> float:
    """Median us per RK4 step of the compiled loop (inputs sampled, no recording)."""
    sim = Simulation(Scenario(controller=controller))
    sim.advance(10)  # compile / load cache
    times = []
    for _ in range(repeats):
        sim.reset()
        t0 = time.perf_counter()
        done = sum(sim.advance(n - k) for k in range(0, n, 1000))
        times.append((time.perf_counter() - t0) / done * 1e6)
    return statistics.median(times)


def paper_run_s(controller: str, repeats: int) -> float:
    """Median wall time of a full 30 s paper run (recording every 10 ms)."""
    times = []
    for _ in range(repeats):
        sim = Simulation(Scenario(controller=controller))
        t0 = time.perf_counter()
        sim.run()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def reference_step_us(controller: str, n: int = 100) -> float:
    """us per RK4 step of the pinocchio + numpy reference loop (4 derivative calls a step)."""
    loop = ReferenceLoop(Scenario(controller=controller))
    y = np.zeros(21)
    y[:7] = Scenario().q0
    t0 = time.perf_counter()
    for i in range(n):
        loop.derivative(i * 1e-3, y)
    return 4 * (time.perf_counter() - t0) / n * 1e6


def startup_s() -> float:
    """Wall time of a fresh process that imports mm-lab and runs 10 ms (numba cache warm)."""
    code = (
        "from app.sim.simulation import Simulation; from app.sim.scenario import Scenario; "
        "Simulation(Scenario()).advance(10)"
    )
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    print_machine()
    dt = Scenario().dt
    print(f"load average (1, 5, 15 min): {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    print(f"closed loop, RK4 at dt = {dt * 1e3:g} ms, controller evaluated in every stage (medians of {args.repeats})")
    print(f"{'controller':<10} {'us/step':>9} {'x real time':>12} {'30 s run [s]':>13} {'pinocchio ref us/step':>22}")
    for c in CONTROLLERS:
        us = kernel_step_us(c, args.repeats)
        run = paper_run_s(c, max(3, args.repeats // 2))
        ref = reference_step_us(c)
        print(f"{c:<10} {us:9.1f} {dt * 1e6 / us:12.1f} {run:13.3f} {ref:15.0f} ({dt * 1e6 / ref:.2f}x)")
    print(f"start-up (import + first 10 ms, numba cache warm): {startup_s():.2f} s")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
