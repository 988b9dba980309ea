"""The Sweep tab without a browser: its axes from the schema, the desk's checks, a real tiny sweep, the twin of
a cell, and who may start one (presenter mode: the unlocked teacher; lab mode: nobody)."""

from __future__ import annotations

import functools

import numpy as np
import polling
import pytest
from live_app import shared
from viser_wire import WireSwarm

from app.errors import ConfigError
from app.sim.forces import SharedForce
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.sim.sweep_engines import SerialEngine
from app.sim.sweep_metrics import Tolerances, run_metrics
from app.ui.run.sim_thread import SimThread
from app.ui.run.sweep_desk import AXIS_SETTINGS, LAB_REASON, SweepAxis, SweepDesk, axis_setting, make_axis
from app.ui.server import AppServer, Rates

wait_for = functools.partial(polling.wait_for, timeout=30.0)
RATES = Rates(scene=10.0, camera=5.0, plots=2.0, paths=1.0, status=4.0)


def test_the_axes_are_the_numeric_settings_with_a_flag_and_a_slider() -> None:
    fields = [s.field for s in AXIS_SETTINGS]
    assert fields == [
        "force_x", "force_y", "force_period", "lam", "K", "Kf", "Ku", "payload", "param_scale", "sensor_noise"
    ]  # fmt: skip
    assert axis_setting("K_f").field == "Kf" and axis_setting("payload").label == "payload"
    with pytest.raises(ConfigError, match="cannot sweep 'duration'"):
        axis_setting("duration")


def test_make_axis_spaces_values_and_checks_them_against_the_setting() -> None:
    assert make_axis(axis_setting("K_f"), 1e-4, 1e-2, 3, True).values == (1e-4, 1e-3, 1e-2)
    assert make_axis(axis_setting("payload"), 0.0, 2.0, 5, False).values == (0.0, 0.5, 1.0, 1.5, 2.0)
    assert make_axis(axis_setting("K"), 20.0, 500.0, 5, True).values == (20.0, 44.7, 100.0, 224.0, 500.0)
    for args, message in (
        ((axis_setting("K"), 100.0, 10.0, 3, True), "needs from < to"),
        ((axis_setting("payload"), 0.0, 2.0, 3, True), "log axis needs from > 0"),
        ((axis_setting("K"), 10.0, 100.0, 11, True), "2 to 10 points"),
        ((axis_setting("payload"), -1.0, 2.0, 3, False), "payload must be >= 0"),
        ((axis_setting("K"), 0.0, 100.0, 3, False), "K must be > 0"),
        ((axis_setting("K"), 100.0, 100.1, 10, False), "do not fit"),
    ):
        with pytest.raises(ConfigError, match=message):
            make_axis(*args)


def test_the_desk_refuses_what_it_cannot_run() -> None:
    desk = SweepDesk(SerialEngine)
    k, kf = make_axis(axis_setting("K"), 50.0, 200.0, 2, True), make_axis(axis_setting("K_f"), 1e-3, 1e-2, 2, True)
    big = SweepAxis(axis_setting("K"), tuple(float(v) for v in range(10, 120, 10)))  # 11 values
    for args, message in (
        ((Scenario(), k, k, "f_settle", 1.0), "two different settings"),
        ((Scenario(), k, kf, "wall_s", 1.0), "unknown metric"),
        ((Scenario(), k, kf, "f_settle", 60.0), "1 to 30 s"),
        ((Scenario(), big, make_axis(axis_setting("K_f"), 1e-3, 1e-2, 10, True), "f_settle", 1.0), "110 runs"),
        ((Scenario(force="drag"), k, kf, "f_settle", 1.0), "cannot replay the drag"),
    ):
        with pytest.raises(ConfigError, match=message):
            desk.start(*args)
    desk.disabled = LAB_REASON
    with pytest.raises(ConfigError, match="off in lab mode"):
        desk.start(Scenario(), k, kf, "f_settle", 1.0)
    assert not desk.running and desk.progress() == (0, 0)


def test_a_tiny_sweep_gives_the_cells_of_headless_runs_and_a_map() -> None:
    desk = SweepDesk(SerialEngine)
    seen: list[int] = []

    class View:
        def sweep_changed(self, d: SweepDesk) -> None:
            seen.append(d.version)

    view = View()
    desk.add_view(view)
    base = Scenario(controller="estimated", payload=0.5)
    k, kf = make_axis(axis_setting("K"), 50.0, 200.0, 2, True), make_axis(axis_setting("K_f"), 1e-3, 1e-2, 2, True)
    assert desk.start(base, k, kf, "f_settle", 2.0) == 4
    wait_for(lambda: not desk.running, what="the sweep's end")
    assert desk.progress() == (4, 4) and seen and seen[-1] == desk.version
    assert [c.overrides for c in desk.cells] == [
        {"K": (50.0,), "Kf": (1e-3,)},
        {"K": (200.0,), "Kf": (1e-3,)},
        {"K": (50.0,), "Kf": (1e-2,)},
        {"K": (200.0,), "Kf": (1e-2,)},
    ]
    cell = desk.cells[1]
    direct = run_metrics(Simulation(base.replace(duration=2.0, **cell.overrides)).run(), Tolerances())
    assert cell.label == f"K = 200, K_f = 0.001: {direct['f_settle']:.3g} s"
    assert desk.image is not None and desk.image.ndim == 3 and desk.image.shape[2] == 4
    assert desk.image[..., :3].std() > 20  # a drawn map, not a blank canvas
    assert "4 runs done" in desk.message


def test_a_twin_keeps_the_cell_fields_whatever_the_live_settings() -> None:
    runner = SimThread(Scenario(controller="estimated"))
    runner.start()
    try:
        runner.compare("estimated", {"K": (50.0,), "Kf": (1e-3,)})
        runner.update(Scenario(controller="estimated", K=(300.0,), force_x=20.0))
        runner.query(lambda s: None)
        twin = runner.twin
        assert twin is not None and isinstance(twin.force, SharedForce)
        assert float(twin.law.K[0]) == 50.0 and float(runner.sim.law.K[0]) == 300.0
        assert twin.scenario.force_x == 20.0  # the rest follows the live settings
        assert runner.snapshot.twin is None or dict(runner.snapshot.twin.overrides) == {"K": (50.0,), "Kf": (1e-3,)}
        runner.compare("estimated", {"force_period": 4.0})
        runner.query(lambda s: None)
        assert runner.twin is not None and not isinstance(runner.twin.force, SharedForce)  # its own force
        assert np.isclose(runner.twin.scenario.force_period, 4.0)
    finally:
        runner.stop()


@pytest.mark.slow
def test_presenter_mode_only_the_unlocked_teacher_starts_a_sweep(swarm: WireSwarm) -> None:
    app = AppServer(
        Scenario(controller="estimated"), port=0, lessons=[], mode="presenter", passcode="1357", rates=RATES
    )
    app.start()
    try:
        viewer, teacher = swarm.connect(app.urls()[0], 2)
        for c in (viewer, teacher):
            wait_for(functools.partial(c.has, "Start sweep"), what="the Sweep tab on each browser")
        desk = shared(app).commands.sweeps
        wait_for(lambda: viewer.disabled(viewer.find("Start sweep")), what="the viewer's Start disabled")
        swarm.set_value(viewer, viewer.find("Start sweep"), True)  # a hand-made click on a disabled button
        wait_for(lambda: "the teacher drives this simulation" in viewer.shown_text(), what="the refusal")
        assert not desk.running and desk.progress() == (0, 0)
        swarm.set_value(teacher, teacher.find("passcode"), "1357")
        swarm.set_value(teacher, teacher.find("Unlock"), True)
        wait_for(lambda: not teacher.disabled(teacher.find("Start sweep")), what="the teacher's panel unlocked")
        for label, value in (("x points", 2), ("y points", 2), ("run [s]", 1.0)):
            swarm.set_value(teacher, teacher.find(label), value)
        wait_for(lambda: "4 runs of 1 s" in teacher.shown_text(), what="the teacher's tab to count 4 runs")
        swarm.set_value(teacher, teacher.find("Start sweep"), True)
        wait_for(lambda: desk.running, what="the sweep to start")
        wait_for(lambda: not desk.running, what="the sweep to end")
        assert desk.progress() == (4, 4) and len(desk.cells) == 4
        wait_for(lambda: "4 runs done" in viewer.shown_text(), what="the viewer to see the result too")
    finally:
        app.stop()


def test_lab_mode_has_no_sweeps(swarm: WireSwarm) -> None:
    app = AppServer(Scenario(), port=0, lessons=[], mode="lab", rates=RATES).start()
    try:
        (student,) = swarm.connect(app.urls()[0], 1)
        wait_for(lambda: "Sweeps are off in lab mode" in student.shown_text(), what="the lab-mode note")
        with pytest.raises(KeyError):
            student.find("Start sweep")
    finally:
        app.stop()
