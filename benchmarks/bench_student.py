"""Cost of a student's Python controller: one obs, one stage, and the Theorem 3 file at dt = 1 ms.

    PYTHONPATH=. python benchmarks/bench_student.py [--duration S] [--repeats N]

Prints medians: building `obs` (the compiled kinematics), reading M_x/C_x and the regressor,
the file's control(obs) with its checks, one whole RK4 stage, then headless runs of the
15-line Theorem 3 (lessons/exercises/solutions/07_parameter_estimation.py) and the 10-line
Theorem 2 as x real time, beside the compiled built-in law.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import timeit
from collections.abc import Callable
from pathlib import Path

import numpy as np
from machine import print_machine  # benchmarks/ is the script's own folder

from app.control import student
from app.control.observation import ControllerModel, Observation
from app.sim import controller_files
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.sim.student_loop import StudentLoop

SOLUTIONS = Path(__file__).resolve().parents[1] / "lessons" / "exercises" / "solutions"
FILES = {"Theorem 3 (15 lines)": "07_parameter_estimation.py", "Theorem 2 (10 lines)": "05_force_estimation.py"}
BUILT_IN = {"Theorem 3 (15 lines)": "adaptive", "Theorem 2 (10 lines)": "estimated"}


def per_call(fn: Callable[[], object], n: int = 5000, repeats: int = 7) -> float:
    """Median µs per call."""
    return statistics.median(timeit.repeat(fn, number=n, repeat=repeats)) / n * 1e6


def pieces(path: Path) -> None:
    """µs per piece of one RK4 stage at the paper's initial state (in this process, as a worker runs them)."""
    sim = Simulation(Scenario(controller="none", duration=1.0))
    law = sim.law
    model = ControllerModel.make(law.geo, law.Pi, law.psi_nominal, law.gains)
    loop = StudentLoop(student.load(path), model, law, sim.plant, sim.limits)
    ref = np.array(sim.reference.sample(np.array([0.0]))).reshape(3, 4)
    ref.flags.writeable = False
    F_sensor = np.zeros(2)
    w = loop.initial_state(sim.y[:7], sim.scenario)
    obs = Observation(0.0, w[:11], ref, F_sensor, w[11:], model)
    X, F = np.ones(4), np.zeros(2)
    rows: dict[str, Callable[[], object]] = {
        "obs built (kinematics)": lambda: Observation(0.0, w[:11], ref, F_sensor, w[11:], model),
        "obs.M_x and obs.C_x (first read)": obs._task_model,
        "obs.regressor(X_dot_r, X_ddot_r)": lambda: obs.regressor(X, X),
        "control(obs) of the file": lambda: loop.controller.control(obs),
        "control(obs) + the contract checks": lambda: loop.controller.command(obs),
        "one RK4 stage (obs, control, plant)": lambda: loop.derivative(0.0, w, ref, F, F_sensor),
    }
    for label, fn in rows.items():
        print(f"{label:36s} {per_call(fn):6.1f} µs")


def realtime(controller: str, duration: float, repeats: int) -> float:
    """Median x real time of a headless run (the simulation's own work, outputs kept)."""
    sc = Scenario(controller=controller, duration=duration)
    Simulation(sc).run(0.01)  # compile/warm
    times = []
    for _ in range(repeats):
        sim = Simulation(sc)
        t0 = time.perf_counter()
        rec = sim.run()
        times.append(time.perf_counter() - t0)
        assert rec.status == "ok", rec.message
    return duration / statistics.median(times)


def main() -> None:
    print_machine()
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for label, name in FILES.items():
        path = SOLUTIONS / name
        controller_files.trust(path)
        print(f"-- {label}: {path.name}")
        pieces(path)
        x_file = realtime(str(path), args.duration, args.repeats)
        x_built = realtime(BUILT_IN[label], args.duration, args.repeats)
        print(
            f"{label} at dt = 1 ms, {args.duration:g} s headless: {x_file:.2f}x real time "
            f"(built-in {BUILT_IN[label]}: {x_built:.1f}x)"
        )


if __name__ == "__main__":
    main()
