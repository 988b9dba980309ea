"""The docs' "how to add" recipes (docs/architecture.md), done for real: a setting is one Scenario field, a force
profile and a controller are one entry each, and what they mean (steady or not, its title, whether it reads the
sensor) lives on them, never switched on their names elsewhere."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap
from dataclasses import dataclass, fields
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from app.cli import build_parser
from app.cli.reference import command_help
from app.control.controllers import CONTROLLERS, ControllerSpec, ForceSource
from app.figures import default_title, figure_for_recording
from app.sim.claims import convergence
from app.sim.forces import FORCE_PROFILES, ForceSettings
from app.sim.scenario import Scenario
from app.sim.simulation import Simulation
from app.ui.publish.page import scenario_rows

ROOT = Path(__file__).resolve().parents[1]


def _recipe_field() -> str:
    """The field that docs/architecture.md's "How to add a setting" tells a reader to add, verbatim."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    recipe = text[text.index("**How to add a setting.**") :]
    block = re.search(r"```python\n(.*?)```", recipe[: recipe.index("**How to add a force profile.**")], re.S)
    assert block is not None, "the setting recipe shows its field in a python block"
    return textwrap.indent(block.group(1), "    ")  # a field of the class body


def test_a_new_setting_is_one_scenario_field(tmp_path: Path) -> None:
    """The recipe performed: the docs' field added to Scenario (in a process of its own, as if scenario.py had been
    edited) gets a flag with help and default, validation, the CSV's scenario line and --from, a sweep axis, a link
    parameter and a bounded, locked, wired widget, with nothing else edited."""
    source = _recipe_field()
    name = re.match(r"\s*(\w+):", source).group(1)  # type: ignore[union-attr]
    assert name not in {f.name for f in fields(Scenario)}  # new, not an existing field moved
    done = subprocess.run(
        [sys.executable, str(ROOT / "tests" / "recipe_setting.py"), source, str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    got = json.loads(done.stdout.strip().splitlines()[-1])
    value, flag = got["value"], got["flag"]
    assert (got["field"], flag, value) == ("sensor_lag", "--sensor-lag", 0.25)
    assert got["run"] == got["serve"] == value and got["default"] == 0.0  # the flag, on run and serve
    assert got["help"].startswith("--sensor-lag S sensor lag [s]: time constant") and "default 0" in got["help"]
    assert "sensor_lag must be >= 0 and <= 1 [s], got 1e+09" in got["too_high"]  # validation, from the declaration
    assert "sensor_lag must be" in got["from_dict_too_low"]
    assert got["csv_line"] == got["read_csv"] == got["from"] == value  # the CSV's scenario line, replayed
    assert got["sweep"] == "sensor_lag" and got["sweep_tab"]  # mm-lab sweep --vary and the Sweep tab's axes
    assert got["link"] == {"sensor_lag": value} and got["link_query"] == "?sensor-lag=0.25"  # a link parameter
    assert any(n.startswith("sensor-lag='-5'") for n in got["link_bad"]), got["link_bad"]
    assert got["label"] == "sensor lag [s]" and got["range"] == [0.0, 0.5]  # the Plant tab's slider
    assert got["locked_with_the_panel"] and got["set"] == value  # a locked panel disables it; it sets the run


@dataclass(frozen=True)
class RampForce:
    """F = F_0 min(t / T, 1): a force that builds up over T = the scenario's force period."""

    name: ClassVar[str] = "ramp"
    F0: tuple[float, float]
    rise: float

    def sample(self, t: np.ndarray) -> np.ndarray:
        """The ramp at times t."""
        return np.minimum(np.atleast_1d(np.asarray(t, dtype=float)) / self.rise, 1.0)[:, None] * np.asarray(self.F0)

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """None: the ramp is continuous."""
        return np.empty(0)

    def steady_from(self) -> float | None:
        """Constant once it has risen."""
        return self.rise

    def describe(self) -> str:
        """Its title."""
        return f"force ramping up to [{self.F0[0]:g}, {self.F0[1]:g}] N over {self.rise:g} s"


def _ramp(s: ForceSettings) -> RampForce:
    return RampForce((s.force_x, s.force_y), s.force_period)


def test_a_new_force_profile_is_a_class_and_one_registry_entry(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(FORCE_PROFILES, "ramp", _ramp)
    args = build_parser().parse_args(["run", "--force", "ramp", "--force-period", "2"])  # the CLI offers it
    assert args.force == "ramp"
    rec = Simulation(Scenario(controller="estimated", force="ramp", force_period=2.0, duration=3.0)).run()
    t, fx = rec.column("t"), rec.column("f_x")
    assert np.allclose(fx, 50.0 * np.minimum(t / 2.0, 1.0))
    assert rec.status == "ok" and abs(rec.column("f_x_hat")[-1] - 50.0) < 5.0  # Theorem 2 chases it


def test_a_ramp_is_judged_steady_after_its_rise_and_titled_by_itself(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(FORCE_PROFILES, "ramp", _ramp)
    rec = Simulation(Scenario(controller="estimated", force="ramp", force_period=1.0, duration=8.0)).run()
    criteria = {c.name: c for c in convergence(rec)}
    assert "max |F - F_hat| in final window [N]" in criteria  # steady over the last 2 s: F_hat -> F is claimed
    assert all(c.passed for c in criteria.values()), [c.describe() for c in criteria.values() if not c.passed]
    rising = Simulation(Scenario(controller="estimated", force="ramp", force_period=30.0, duration=3.0)).run()
    assert [c.name for c in convergence(rising)] == ["run completed (status ok)"]  # still rising: bounded only
    assert "force ramping up to [50, 20] N over 1 s" in default_title(rec)
    assert "ramp" in build_parser().parse_args(["sweep", "--vary", "force=ramp,constant"]).vary[0]


def test_a_new_controller_is_one_spec(monkeypatch: pytest.MonkeyPatch) -> None:
    """A sensor-fed controller that also adapts Psi: nothing else names it, everything reads its spec."""
    spec = ControllerSpec("sensor_adaptive", ForceSource.SENSOR, True, "Sensor and parameter adaptation", "(43), (45)")
    monkeypatch.setitem(CONTROLLERS, spec.name, spec)
    assert build_parser().parse_args(["run", "--controller", spec.name]).controller == spec.name
    rec = Simulation(Scenario(controller=spec.name, duration=2.0)).run()
    assert np.allclose(rec.columns("f_x_hat", "f_y_hat"), [50.0, 20.0])  # the sensor's reading
    assert np.abs(rec.column("m_c_hat")[-1]) > 0  # Psi_hat adapted from 0
    names = [c.name for c in convergence(rec)]
    assert "max |dPsi_hat/dt| in final window" in names and "max |F - F_hat| in final window [N]" not in names
    measured = Simulation(Scenario(controller="measured", duration=2.0)).run()
    # the figure draws Psi panels for an adapting controller, and only for one
    assert len(figure_for_recording(rec).axes) > len(figure_for_recording(measured).axes)
    # the published page shows its sensor row, and the help texts name both sensor readers
    rows = dict(scenario_rows(Scenario(controller=spec.name), spec))
    assert "force sensor" in rows
    help_text = " ".join(command_help("run").split())
    assert help_text.count("only the measured and sensor_adaptive controllers read the sensor") == 2
    assert "measured controller reads the sensor" not in help_text


def test_a_new_slider_is_one_declaration(monkeypatch: pytest.MonkeyPatch) -> None:
    """Declaring torque_limit for the Plant tab gives it a bounded, locked, wired slider: no panel edits."""
    import dataclasses

    from live_app import panel, shared
    from polling import wait_for

    from app.sim import settings
    from app.ui.panel.panels import set_value
    from app.ui.server import AppServer

    declared = tuple(
        dataclasses.replace(s, tab="Plant", gui_range=(1.0, 100.0), step=1.0) if s.field == "torque_limit" else s
        for s in settings.SETTINGS
    )
    monkeypatch.setattr(settings, "SETTINGS", declared)
    app = AppServer(Scenario(), port=0, lessons=[], wait_for_client=False).start()
    try:
        widget = panel(app).panels.settings["torque_limit"]
        (slider,) = widget.handles
        assert slider.label == "torque limit [N m]" and (slider.min, slider.max) == (1.0, 100.0)
        assert slider in panel(app).panels.controls  # a locked panel disables it
        set_value(slider, 20.0)  # as a browser's change arrives: through the widget's callback
        wait_for(lambda: shared(app).commands.scenario.torque_limit == 20.0, what="torque limit 20 N m")
        wait_for(lambda: shared(app).runner.query(lambda s: float(s.law.tau_max[0])) == 20.0, what="the sim's limit")
    finally:
        app.stop()
