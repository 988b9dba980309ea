"""Every user-facing setting in one registry: the validation, the CLI flags, links and the GUI come from here.

A setting of a run is declared once, on its `Scenario` field (app.sim.scenario, with
`app.sim.schema.declare`): the field's default, and a `Setting` with its label in the paper's
notation, unit, valid range, GUI range and step, log scale, tab, the paper's equation and a
one-line help. This module adds the knobs of the live app that are not part of a run's definition
(`scope="live"`: speed, the drag spring) and collects them all. Consumers:

- `Scenario.__post_init__` checks each field against its Setting (`Setting.check`);
- `app.cli.scenario_options` makes one flag per Setting with `flag` (help text and default generated);
- `app.ui.panel.links` takes a link parameter for each one with a flag and a tab;
- the live app's panels make one widget per GUI component of each Setting with a `tab`.

Adding a setting of a run is one Scenario field; a slider of the live app only, one `Setting(...)` here.
"""

from __future__ import annotations

from app.errors import ConfigError
from app.sim.scenario import SCENARIO_SETTINGS
from app.sim.schema import Setting

#: The panel tabs, in the order they appear.
TABS: tuple[str, ...] = ("Run", "Controller", "Force", "Plant")

#: The live app's knobs (not part of a run; their values live in the app: its speed, its drag spring).
LIVE_SETTINGS: tuple[Setting, ...] = (
    Setting("speed", "speed ×", "simulated seconds per real second", lo=0.1, hi=4.0, step=0.1, tab="Run", scope="live"),
    Setting(
        "drag_stiffness",
        "k_s",
        "stiffness of the drag handle's spring F = k_s (p_handle − p_ee)",
        unit="N/m",
        lo=20.0,
        hi=2000.0,
        log=True,
        tab="Force",
        scope="live",
    ),
    Setting(
        "drag_max",
        "F_max",
        "largest force the drag spring applies",
        unit="N",
        lo=10.0,
        hi=300.0,
        step=5.0,
        tab="Force",
        scope="live",
    ),
)

#: Every setting: the Scenario's fields in their order (that of `mm-lab run --help`), then the live knobs.
SETTINGS: tuple[Setting, ...] = SCENARIO_SETTINGS + LIVE_SETTINGS
SETTING: dict[str, Setting] = {s.field: s for s in SETTINGS}
#: The settings the command line takes.
CLI_SETTINGS: tuple[Setting, ...] = tuple(s for s in SETTINGS if s.flag)


def setting(field: str) -> Setting:
    """The named setting, or a ConfigError listing them."""
    try:
        return SETTING[field]
    except KeyError:
        raise ConfigError(f"unknown setting {field!r}; known: {sorted(SETTING)}") from None


def tab_settings(tab: str) -> tuple[Setting, ...]:
    """The settings a GUI tab shows, in declaration order."""
    return tuple(s for s in SETTINGS if s.tab == tab)


def by_flag(name: str) -> Setting:
    """The setting of a CLI option named without its dashes (`kf`, `force-x`, `lambda`)."""
    for s in CLI_SETTINGS:
        if s.flag == "--" + name:
            return s
    raise ConfigError(f"unknown option {name!r}; choose one of {[s.flag.lstrip('-') for s in CLI_SETTINGS if s.flag]}")
