"""Cost of a student's Python controller: one obs, one stage, and the Theorem 3 file at dt = 1 ms.

    PYTHONPATH=. python benchmarks/bench_student.py [--duration S] [--repeats N]

Prints medians: building `obs` (a fresh buffer, the compiled kinematics, its views), reading
M_x/C_x and the regressor, the file's control(obs) with its checks, the stage's compiled kernel,
one RK4 step of the loop in this process, then headless runs of the 15-line Theorem 3
(lessons/exercises/solutions/07_parameter_estimation.py) and the 10-line Theorem 2 as x real
time (the file in its supervised worker), beside the compiled built-in law.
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

from app.control import obs_buffer, student
from app.control.observation import ControllerModel, Observation
from app.sim import controller_files
from app.sim import student_stage as stage
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.sim.student_loop import StudentLoop

SOLUTIONS = Path(__file__).resolve().parents[1] / "lessons" / "exercises" / "solutions"
FILES = {"Theorem 3 (15 lines)": "07_parameter_estimation.py", "Theorem 2 (10 lines)": "05_force_estimation.py"}
BUILT_IN = {"Theorem 3 (15 lines)": "adaptive", "Theorem 2 (10 lines)": "estimated"}
STEPS = 100  #: steps of the loop timed in this process (one request's worth)


def per_call(fn: Callable[[], object], n: int = 5000, repeats: int = 7) -> float:
    """Median µs per call."""
    return statistics.median(timeit.repeat(fn, number=n, repeat=repeats)) / n * 1e6


def pieces(path: Path) -> None:
    """µs per piece of one RK4 stage at the paper's initial state (in this process, as a worker runs them)."""
    sim = Simulation(Scenario(controller="none", duration=1.0))
    law = sim.law
    model = ControllerModel.make(law.geo, law.Pi, law.psi_nominal, law.gains)
    loop = StudentLoop(student.load(path), model, law, sim.plant, sim.limits)
    starts, hs, ends = sim._plan(0, STEPS)
    refs, forces, sensors = sim._inputs(starts, hs)
    log_after = (ends > 0) & (ends % sim.log_every == 0)
    ref = refs[0, 0].copy()
    ref.flags.writeable = False
    F_sensor = np.zeros(2)
    F_sensor.flags.writeable = False
    w = loop.initial_state(sim.y[:7], sim.scenario)
    size = obs_buffer.size(loop.controller.n_states)

    def observe() -> Observation:
        buf = np.empty(size)
        obs_buffer.observe_state_into(w, model.geo, buf)
        return Observation.of(0.0, buf, ref[0], ref[1], ref[2], F_sensor, model)

    obs = observe()
    returns = loop.controller.returned(loop.controller.control(obs))
    tau, state_dot = returns[0], returns[1]
    F_hat = stage.NO_F_HAT if returns[2] is None else returns[2]
    psi_hat = stage.NO_PSI_HAT if returns[3] is None else returns[3]
    buf = np.empty(size)
    stage.begin_into(loop._ws, w, buf)
    pushes, X = np.array(forces), np.ones(4)

    control, ndarray = loop.controller.control, np.ndarray

    def checked() -> object:
        """As `StudentLoop._step` checks a return: its keys and types here, lengths and values compiled."""
        try:
            out = control(obs)
        except BaseException as exc:
            raise loop.controller.failure(exc, control, "control(obs)") from None
        get = out.get
        tau, state_dot = get("tau"), get("state_dot")
        F_hat, psi_hat = get("F_hat", stage.NO_F_HAT), get("psi_hat", stage.NO_PSI_HAT)
        assert type(out) is dict and type(tau) is ndarray and type(state_dot) is ndarray
        assert type(F_hat) is ndarray and type(psi_hat) is ndarray
        return stage.returns_finite(tau, state_dot, F_hat, psi_hat)

    rows: dict[str, Callable[[], object]] = {
        "obs built (buffer, kinematics, views)": observe,
        "obs.M_x and obs.C_x (first read)": obs._task_model,
        "obs.regressor(X_dot_r, X_ddot_r)": lambda: obs.regressor(X, X),
        "control(obs) of the file": lambda: loop.controller.control(obs),
        "control(obs) + the contract checks": checked,
        "stage kernel (plant, RK4, next obs)": lambda: stage.stage_into(
            loop._ws, tau, state_dot, F_hat, psi_hat, pushes, 0, 1, hs[0], buf
        ),
    }
    for label, fn in rows.items():
        print(f"{label:40s} {per_call(fn):6.1f} µs")
    args = (w, starts, hs, refs, forces, sensors, log_after, ends > 0)
    step = statistics.median(timeit.repeat(lambda: loop.steps(*args), number=1, repeat=21)) / STEPS * 1e6
    print(f"{'one RK4 step, the loop (4 stages, rows)':40s} {step:6.1f} µs = 4 x {step / 4:.1f} µs")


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
