"""The settings schema is the one place a setting is declared: Scenario, CLI and its help follow from it."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from app.cli import build_parser
from app.cli.reference import expand
from app.errors import ConfigError
from app.model.robot import load_robot
from app.sim.recorder import read_csv
from app.sim.recording_io import read_recording
from app.sim.scenario import Scenario
from app.sim.settings import CLI_SETTINGS, SCENARIO_SETTINGS, SETTINGS, TABS, Setting, by_flag, setting
from app.sim.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]


def _run_parser() -> object:
    parser = build_parser()
    return next(a for a in parser._subparsers._group_actions[0].choices.values() if a.prog.endswith(" run"))  # type: ignore[union-attr]


def test_every_scenario_field_is_declared_once() -> None:
    fields = {f.name for f in dataclasses.fields(Scenario)} - {"extra"}
    declared = [s.field for s in SCENARIO_SETTINGS]
    assert sorted(declared) == sorted(fields)
    assert len({s.field for s in SETTINGS}) == len(SETTINGS)
    assert all(s.tab in (None, *TABS) for s in SETTINGS)


def test_every_declared_value_range_is_enforced_by_the_scenario() -> None:
    for s in SCENARIO_SETTINGS:
        if s.kind in ("float", "int") and math.isfinite(s.hi):
            with pytest.raises(ConfigError, match=s.field):
                Scenario.from_dict({s.field: s.hi * 2 + 1})
        if s.kind == "vector" and s.lo_open:
            with pytest.raises(ConfigError, match=s.field):
                Scenario.from_dict({s.field: (0.0,) * s.sizes[0]})


def test_gui_ranges_lie_inside_the_valid_ranges() -> None:
    for s in SETTINGS:
        if s.tab and s.kind in ("float", "vector"):
            lo, hi = s.widget_range()
            assert lo < hi and (lo > s.lo or (lo == s.lo and not s.lo_open)) and hi <= s.hi, s.field


def test_docs_flags_are_the_generated_flags_with_their_defaults_in_help() -> None:
    readme = expand((ROOT / "docs" / "run.md").read_text())
    usage = re.search(r"```text\nmm-lab run (.*?)```", readme, re.S)
    assert usage is not None
    documented = set(re.findall(r"--[a-z][a-z0-9-]*", usage.group(1)))
    parser = _run_parser()
    offered = {o for a in parser._actions for o in a.option_strings}  # type: ignore[attr-defined]
    assert documented <= offered, documented - offered
    help_text = parser.format_help()  # type: ignore[attr-defined]
    for s in CLI_SETTINGS:
        assert s.flag in help_text
    options = help_text.split("options:")[1]  # past the usage lines, which name every flag too
    for flag in ("--tol-position", "--tol-force", "--tol-psi-rate", "--tol-window", "--call-limit", "--memory-limit"):
        line = options[options.index(flag) :].split("\n--")[0]
        assert "default" in " ".join(options[options.index(flag) :].split()[:20]), line


def test_vary_names_resolve_to_settings() -> None:
    assert by_flag("kf").field == "Kf" and by_flag("lambda").field == "lam" and by_flag("force-x").field == "force_x"
    with pytest.raises(ConfigError, match="choose one of"):
        by_flag("gain")
    with pytest.raises(ConfigError, match="known"):
        setting("nope")


def test_a_new_setting_is_one_declaration() -> None:
    """The recipe of README's developer notes: a Setting checks values, describes itself, makes a flag."""
    s = Setting(
        "wheel_slip", "slip", "a made-up knob", unit="m/s", lo=0.0, hi=1.0, flag="--wheel-slip", tab="Plant", step=0.05
    )
    s.check(0.5)
    with pytest.raises(ConfigError, match=r"wheel_slip must be >= 0 and <= 1 \[m/s\], got 2"):
        s.check(2.0)
    assert s.widget_range() == (0.0, 1.0) and s.widget_labels() == ("slip [m/s]",)


def test_old_external_force_reads_as_drag() -> None:
    assert Scenario(force="external").force == "drag"
    assert Scenario.from_dict({"force": "external"}).force == "drag"


def test_run_too_large_for_memory_is_refused_up_front() -> None:
    with pytest.raises(ConfigError, match="rows would need"):
        Scenario(dt=1e-5, log_dt=1e-5, duration=300.0)
    with pytest.raises(ConfigError, match="duration must be"):
        Scenario(duration=1e7)


def test_divergence_cause_at_a_singular_pose_is_a_reason_not_an_exception() -> None:
    """J_e singular at the last good state used to raise SingularJacobianError out of advance()."""
    sim = Simulation(Scenario(duration=1.0))
    sim.y[6] = 0.0  # theta_2 = 0: the arm stretched, J_e singular
    cause = sim._divergence_cause()
    assert "nearly singular" in cause


def test_recording_carries_its_plant_psi(tmp_path: Path) -> None:
    """A run on another URDF: the figure's 'true Psi' is that robot's, also after a CSV round trip."""
    text = load_robot().urdf_path.read_text()
    heavier = re.sub(
        r'(<link name="link_2">.*?<mass value=")([0-9.]+)', lambda m: m.group(1) + "2.14", text, count=1, flags=re.S
    )
    assert heavier != text
    path = tmp_path / "heavier.urdf"
    path.write_text(heavier)
    robot = load_robot(path)
    rec = Simulation(Scenario(duration=0.05), robot).run()
    from app.figures import true_psi

    assert rec.psi_true is not None and rec.psi_true[3] == pytest.approx(2.14)
    assert true_psi(rec)[3] == pytest.approx(2.14)
    rec.write_csv(tmp_path / "run.csv")
    for back in (read_csv(tmp_path / "run.csv"), read_recording(tmp_path / "run.csv").recording):
        assert back.psi_true is not None and np.allclose(back.psi_true, rec.psi_true, rtol=1e-9)


@pytest.mark.parametrize(
    "argv",
    [["run", "--kf", "abc"], ["run", "--kf", "-1"], ["run", "--controller", "x"], ["serve", "--port", "70000"]],
)
def test_every_cli_error_has_one_prefix(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    from app.cli import main

    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert info.value.code == 2 and len(err.splitlines()) == 1 and err.startswith("mm-lab: error: "), err


def test_a_setting_is_declared_on_its_field_and_the_gains_travel_in_one_container() -> None:
    """One declaration per setting (its default and its Setting on the Scenario field); Gains has no defaults of
    its own, and the law gets the Scenario's gains as one Gains."""
    from app.control.gains import Gains
    from app.sim.schema import SETTING_KEY

    for f in dataclasses.fields(Scenario):
        if f.name != "extra":
            assert f.metadata[SETTING_KEY].label == setting(f.name).label, f.name
    assert Gains._field_defaults == {}
    law = Simulation(Scenario(Kf=(1e-3, 2e-3), duration=0.01)).law
    assert isinstance(law.gains, Gains) and np.array_equal(law.gains.Kf, [1e-3, 2e-3])
    assert np.array_equal(law.gains.K, Scenario().gains().K)
