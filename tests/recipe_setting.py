"""Performs docs/architecture.md's "How to add a setting" in this process, then reports what became of it.

Run by `tests/test_recipes.py` in a process of its own (`python tests/recipe_setting.py FIELD_SOURCE OUT_DIR`):
app/sim/scenario.py is loaded as `app.sim.scenario` with the recipe's field added to `Scenario` (as if
the file had been edited), before anything else of the app is imported, so every module sees that
Scenario. Nothing else is touched. Prints one JSON object: what the CLI, validation, the CSV, a link,
a sweep and the panel made of the new field.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "app" / "sim" / "scenario.py"
#: Where the recipe's field goes: just before Scenario's last field (its free-form notes).
ANCHOR = "\n    extra: dict[str, Any] = "


def load_scenario_with(field_source: str) -> None:
    """Import app.sim.scenario from its source with `field_source` added to the Scenario's fields."""
    import app.sim

    text = SCENARIO.read_text()
    at = text.index(ANCHOR) + 1
    spec = importlib.util.spec_from_loader("app.sim.scenario", loader=None, origin=str(SCENARIO))
    assert spec is not None
    module = importlib.util.module_from_spec(spec)
    module.__file__ = str(SCENARIO)
    sys.modules["app.sim.scenario"] = module
    exec(compile(text[:at] + field_source + text[at:], str(SCENARIO), "exec"), module.__dict__)
    app.sim.scenario = module  # type: ignore[attr-defined]


def _error(fn: Any) -> str:
    from app.errors import MMLabError

    try:
        fn()
    except MMLabError as exc:
        return str(exc)
    return ""


def cli_and_files(name: str, flag: str, value: float, out: Path) -> dict[str, Any]:
    """The flag of `run` and `serve` and its help, validation, the CSV's scenario line and --from, a sweep."""
    from app.cli import build_parser
    from app.cli.reference import command_help
    from app.cli.scenario_options import scenario_from_args
    from app.cli.vary import ScenarioOptions
    from app.sim.recorder import read_csv
    from app.sim.scenario import Scenario
    from app.sim.simulation import Simulation
    from app.ui.run.sweep_desk import AXIS_SETTINGS

    parser = build_parser()
    run = scenario_from_args(parser.parse_args(["run", flag, str(value)]))
    serve = scenario_from_args(parser.parse_args(["serve", flag, str(value)]))
    help_text = " ".join(command_help("run").split())
    csv = out / "run.csv"
    Simulation(Scenario(duration=0.05).replace(**{name: value})).run().write_csv(csv)
    line = next(ln for ln in csv.read_text().splitlines() if ln.startswith("# scenario: "))
    replayed = scenario_from_args(parser.parse_args(["run", "--from", str(csv)]))
    sweep = ScenarioOptions().check_name(flag.lstrip("-"))  # what `mm-lab sweep --vary sensor-lag=...` resolves
    return {
        "run": getattr(run, name),
        "serve": getattr(serve, name),
        "default": getattr(Scenario(), name),
        "help": help_text[help_text.rindex(flag) :][:300],  # the options section, past the usage
        "too_high": _error(lambda: Scenario().replace(**{name: 1e9})),
        "from_dict_too_low": _error(lambda: Scenario.from_dict({name: -1.0})),
        "csv_line": json.loads(line[len("# scenario: ") :]).get(name),
        "read_csv": read_csv(csv).scenario.get(name),
        "from": getattr(replayed, name),
        "sweep": sweep.dest,
        "sweep_tab": name in [s.field for s in AXIS_SETTINGS],
    }


def link_and_panel(name: str, flag: str, value: float) -> dict[str, Any]:
    """A link's parameter (and a bad one's notice), and the panel's widget, wired to the run."""
    sys.path.insert(0, str(ROOT / "tests"))
    from live_app import panel, shared
    from polling import wait_for

    from app.sim.scenario import Scenario
    from app.ui.panel.links import link_query, parse_link
    from app.ui.panel.panels import set_value
    from app.ui.server import AppServer

    key = flag.lstrip("-")
    good, bad = parse_link(f"?{key}={value}", Scenario()), parse_link(f"?{key}=-5", Scenario())
    app = AppServer(Scenario(), port=0, lessons=[], wait_for_client=False).start()
    try:
        widget = panel(app).panels.settings[name]
        (slider,) = widget.handles
        set_value(slider, value)  # as a browser's change arrives: through the widget's callback
        wait_for(lambda: getattr(shared(app).commands.scenario, name) == value, what=f"{name} = {value}")
        return {
            "link": good.changes,
            "link_bad": list(bad.notices),
            "link_query": link_query(Scenario().replace(**{name: value})),
            "label": slider.label,
            "range": [slider.min, slider.max],
            "locked_with_the_panel": slider in panel(app).panels.controls,
            "set": getattr(shared(app).commands.scenario, name),
        }
    finally:
        app.stop()


def main(field_source: str, out: Path) -> None:
    """Add the field, then report on it (its name, flag and a valid value are read from its declaration)."""
    load_scenario_with(field_source)
    from app.sim.scenario import SCENARIO_SETTINGS

    s = SCENARIO_SETTINGS[-1]
    assert s.flag is not None and s.gui_range is not None
    value = round((s.gui_range[0] + s.gui_range[1]) / 2, 6)
    report = {"field": s.field, "flag": s.flag, "value": value}
    report |= cli_and_files(s.field, s.flag, value, out)
    report |= link_and_panel(s.field, s.flag, value)
    print(json.dumps(report))


if __name__ == "__main__":
    main(sys.argv[1], Path(sys.argv[2]))
