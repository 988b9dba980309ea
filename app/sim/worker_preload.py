"""Imported once by the supervisor's forkserver: every kernel a controller file's run uses, warmed.

Its import is its job (`multiprocessing`'s forkserver preload imports modules, nothing more): the
workers forked from that server then start with compiled kernels instead of loading each from
numba's cache (~0.3-0.7 s per worker, measured).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from app.control.observation import ControllerModel
from app.control.student import LoadedController
from app.sim import controller_worker  # noqa: F401  (the workers' code, imported before any fork)
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.sim.student_loop import StudentLoop


def _control(obs: object) -> dict[str, np.ndarray]:
    """Reads what a law reads (the kinematics, M_x, C_x, Y) so that each kernel is compiled."""
    o: object = obs
    _ = o.M_x @ o.C_x  # type: ignore[attr-defined]
    Y = o.regressor(np.zeros(4), np.zeros(4))  # type: ignore[attr-defined]
    return {"tau": np.zeros(4) + 0.0 * Y[:, 0], "F_hat": np.zeros(2)}


def warm() -> None:
    """Two steps of the Python loop with a controller defined here (every kernel it calls one by one).

    Not the built-in's fused loop (`warm_up`): a worker never runs it, and compiling it from a cold
    cache made a controller file's first run cost the built-in's first run and its own on top.
    """
    sim = Simulation(Scenario(controller="none"))
    law = sim.law
    model = ControllerModel.make(law.geo, law.Pi, law.psi_nominal, law.gains)
    ctrl = LoadedController(Path("<warm-up>"), "warm-up", 0, _control, None, 0.0)
    loop = StudentLoop(ctrl, model, law, sim.plant, sim.limits)
    starts, hs, _ = sim._plan(0, 2)
    refs, forces, sensors = sim._inputs(starts, hs)
    w0 = loop.initial_state(sim.y[:7], sim.scenario)
    loop.steps(w0, starts, hs, refs, forces, sensors, np.ones(2, dtype=bool))


try:
    warm()
except Exception:  # a worker still works cold (it compiles or loads the kernels itself)
    import traceback

    traceback.print_exc()
