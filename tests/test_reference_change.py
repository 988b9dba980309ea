"""Changing the trajectory mid-run (issue 11, A2): the live app restarts at t = 0; a headless
Simulation that takes the new reference mid-run names the reference jump when it stops."""

from __future__ import annotations

import functools
import time

import numpy as np
import polling
import pytest
from live_app import panel, shared
from viser_wire import shown

from app.control.references import make_reference
from app.sim.divergence import REFERENCE_JUMP, reference_jump
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.ui.panel.panels import set_value
from app.ui.server import AppServer

wait_for = functools.partial(polling.wait_for, timeout=15.0)


def test_reference_jump_measures_the_larger_of_the_two_task_points() -> None:
    paper, hold = make_reference("paper"), make_reference("hold")
    assert reference_jump(paper, hold, 0.0) == pytest.approx(0.0, abs=1e-12)  # both start at X_d(0)
    # at t = 15 s the paper's platform point is at x = 3 m, the hold reference at 0
    assert reference_jump(paper, hold, 15.0) == pytest.approx(np.hypot(3.0, 0.25 * np.sin(3 * np.pi)), rel=1e-9)


@pytest.mark.parametrize(("controller", "new"), [("adaptive", "hold"), ("estimated", "exciting")])
def test_a_stop_after_a_live_trajectory_change_names_the_reference_jump(controller: str, new: str) -> None:
    sim = Simulation(Scenario(controller=controller))
    sim.run(10.0)
    sim.update(sim.scenario.replace(trajectory=new))
    assert sim.jump is not None and sim.jump.size > REFERENCE_JUMP and sim.jump.t == pytest.approx(10.0)
    sim.run(20.0)
    assert sim.stop is not None, f"paper -> {new} at 10 s no longer stops: the test needs another case"
    assert "reference jumped" in sim.stop.message and f"from paper to {new}" in sim.stop.message
    assert "parameter adaptation" not in sim.stop.message  # not blamed on K_u any more


def test_a_change_that_keeps_the_reference_is_no_jump() -> None:
    sim = Simulation(Scenario())
    sim.run(1.0)
    sim.update(sim.scenario.replace(Kf=(1e-2,)))
    assert sim.jump is None
    sim.reset()
    sim.update(sim.scenario.replace(trajectory="hold"))  # at t = 0 both are at X_d(0)
    assert sim.jump is None


def test_choosing_a_trajectory_in_the_app_restarts_at_t0_and_says_so() -> None:
    lab = AppServer(Scenario(), port=0, lessons=[], wait_for_client=False).start()
    try:
        wait_for(lambda: shared(lab).runner.snapshot.t > 3.0, what="3 s of the paper trajectory")
        generation = shared(lab).runner.snapshot.generation
        set_value(panel(lab).panels.trajectory, "hold")
        wait_for(lambda: shared(lab).runner.snapshot.generation > generation, what="the restart")
        snap = shared(lab).runner.snapshot
        assert snap.t < 1.0 and snap.scenario.trajectory == "hold"
        lab.render_loop.round(time.monotonic())
        assert "restarted at t = 0" in shown(panel(lab).panels.status.content)
        wait_for(lambda: shared(lab).runner.snapshot.t > 2.0, what="2 s on the new trajectory")
        assert shared(lab).runner.snapshot.stop is None
    finally:
        lab.stop()
