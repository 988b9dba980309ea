"""The scenario flags shared by `run` and `serve`, and the Scenario they describe."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from app.errors import MMLabError
from app.sim.scenario import Scenario
from app.sim.settings import CLI_SETTINGS, Setting


def _default_text(value: Any) -> str:
    """A Scenario default as --help shows it."""
    if isinstance(value, tuple):
        return " ".join(f"{v:g}" for v in value)
    if isinstance(value, float):
        return "none" if math.isinf(value) else f"{value:g}"
    return str(value)


class _EveryController(argparse.Action):
    """--controller given again and again (serve): the first is the run's, `controllers` lists all."""

    def __call__(self, parser: Any, namespace: argparse.Namespace, values: Any, option: str | None = None) -> None:
        given = [*(getattr(namespace, "controllers", None) or []), values]
        namespace.controllers = given
        setattr(namespace, self.dest, given[0])


def _add_setting(group: Any, s: Setting, default: Any, many_controllers: bool = False) -> None:
    """One flag for one Setting: type, nargs, metavar and help (with the default) from its declaration."""
    text = f"{s.label}{s.unit_suffix}: {s.help}"
    if s.eq:
        text += f", {s.eq}"
    extra = s.cli_help() if callable(s.cli_help) else s.cli_help
    if extra:
        text += f"; {extra}"
    kw: dict[str, Any] = {"dest": s.field, "metavar": s.metavar}
    if s.kind == "choice":
        kw.update(choices=list((s.cli_choices or s.choices or tuple)()), metavar=None)
        if s.field == "controller":  # or a student's controller file (app.control.student)
            text += "; or FILE.py, your own controller (docs: Write your own controller)"
            kw.update(type=_controller_choice, metavar="{" + ",".join(kw.pop("choices")) + ",FILE.py}")
            if many_controllers:
                text += "; repeat it to offer more files in the controller and compare-with dropdowns (the first runs)"
                kw["action"] = _EveryController
    elif s.kind == "vector":
        kw.update(type=float, nargs="+" if len(s.sizes) > 1 else s.sizes[0])
        text += f" ({' or '.join(str(n) for n in s.sizes)} values)"
    else:
        kw["type"] = int if s.kind == "int" else float
    if default is not None:
        text += f"; default {_default_text(default)}"
    group.add_argument(s.flag, help=text.replace("%", "%%"), **kw)


def add_scenario_options(p: argparse.ArgumentParser, many_controllers: bool = False) -> None:
    """The scenario flags shared by run and serve, one per Setting with a flag; None means 'scenario default'.

    many_controllers: --controller may be repeated (serve), all of them in `controllers`.
    """
    defaults = Scenario()
    g = p.add_argument_group("scenario (defaults: the paper's section 5)")
    for s in CLI_SETTINGS:
        _add_setting(g, s, getattr(defaults, s.field), many_controllers)
    g.add_argument("--from", dest="from_file", metavar="FILE", help="start from the scenario of a CSV or JSON output")
    g.add_argument("--urdf", metavar="FILE", help="robot description (default: the paper's robot, shipped)")


def _controller_choice(value: str) -> str:
    """A built-in controller's name or a path ending in .py (argparse type)."""
    from app.control.controllers import CONTROLLERS, is_controller_file

    if value in CONTROLLERS or is_controller_file(value):
        return value
    raise argparse.ArgumentTypeError(f"invalid choice: {value!r} (choose from {', '.join(CONTROLLERS)} or a FILE.py)")


def scenario_from_args(args: argparse.Namespace) -> Any:
    """The Scenario the flags describe (a --from file first, explicit flags over it)."""
    from app.control.controllers import is_controller_file

    base: dict[str, Any] = {}
    if getattr(args, "from_file", None):
        base = load_scenario_dict(Path(args.from_file))
        named = base.get("controller")
        if isinstance(named, str) and is_controller_file(named) and getattr(args, "controller", None) is None:
            raise MMLabError(
                f"--from: {args.from_file} ran the controller file {named}; mm-lab runs a controller file only "
                f"when the command line names it: add --controller {named}"
            )
    for s in CLI_SETTINGS:
        value = getattr(args, s.field, None)
        if value is not None:
            base[s.field] = tuple(value) if s.kind == "vector" else value
    if base.get("force") in ("drag", "external", "callable") and getattr(args, "command", "") == "run":
        raise MMLabError(
            f"--from: that run was pushed by a {base['force']} force (the live drag or a script), which a "
            "headless run cannot replay; choose a force with --force"
        )
    if getattr(args, "dt", None) is not None and getattr(args, "log_dt", None) is None:
        dt = float(args.dt)  # keep rows ~10 ms apart, on a whole number of steps
        base["log_dt"] = dt * max(1, round(0.01 / dt)) if dt > 0 else 0.01
    return Scenario.from_dict(base)


def load_scenario_dict(path: Path) -> dict[str, Any]:
    """The scenario stored in an mm-lab CSV ('# scenario:' line) or summary JSON."""
    if not path.is_file():
        raise MMLabError(f"--from: no such file {path}")
    try:
        text = path.read_text()
        if path.suffix == ".json":
            data = json.loads(text)
            found = data.get("scenario", data) if isinstance(data, dict) else None
        else:
            line = next((ln for ln in text.splitlines()[:20] if ln.startswith("# scenario: ")), None)
            found = json.loads(line[len("# scenario: ") :]) if line else None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MMLabError(f"--from: cannot read a scenario from {path}: {exc}") from None
    if not isinstance(found, dict):
        raise MMLabError(f"--from: {path} holds no scenario (an mm-lab CSV has a '# scenario:' line)")
    return dict(found)


def scenario_flags_given(args: argparse.Namespace) -> list[str]:
    """The scenario flags on the command line (their defaults are None), as typed; --urdf is not one."""
    given = [s.flag for s in CLI_SETTINGS if s.flag and getattr(args, s.field, None) is not None]
    return [*given, "--from"] if getattr(args, "from_file", None) is not None else given


def scenario_from_settings(settings: Mapping[str, Any]) -> Any:
    """The Scenario `mm-lab run` builds from these flags, given by field name (`duration=10`, `K=(100, 80)`).

    The notebook's `Lab` (app.notebook) takes its settings through here: each value is converted and
    checked as argparse converts the flag's text (type, number of values, choices), then
    `scenario_from_args` checks them all as it does for the command line.
    """
    by_field = {s.field: s for s in CLI_SETTINGS}
    unknown = sorted(set(settings) - set(by_field))
    if unknown:
        raise MMLabError(f"unknown settings {unknown}; the settings (mm-lab run's flags): {sorted(by_field)}")
    args = argparse.Namespace(command="run", from_file=None, **dict.fromkeys(by_field))
    for field, value in settings.items():
        setattr(args, field, _as_flag(by_field[field], value))
    return scenario_from_args(args)


def _as_flag(s: Setting, value: Any) -> Any:
    """One setting's value as argparse would have parsed it from s.flag's text; MMLabError as its error."""
    if s.kind == "vector":
        values = list(value) if isinstance(value, (list, tuple)) else [value]
        if len(s.sizes) == 1 and len(values) != s.sizes[0]:  # nargs=N (several sizes: nargs="+", checked later)
            raise MMLabError(f"argument {s.flag}: expected {s.sizes[0]} arguments, got {value!r}")
        return tuple(_number(s, v, float) for v in values)
    if s.kind == "choice":
        choices = list((s.cli_choices or s.choices or tuple)())
        if s.field == "controller":
            return _controller_choice_or_error(value)
        if value not in choices:
            raise MMLabError(f"{s.flag}: invalid choice: {value!r} (choose from {', '.join(map(str, choices))})")
        return value
    return _number(s, value, int if s.kind == "int" else float)


def _number(s: Setting, value: Any, kind: type) -> Any:
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise MMLabError(f"{s.flag}: invalid {kind.__name__} value: {value!r}")
    try:
        number = kind(value)
    except (TypeError, ValueError):
        raise MMLabError(f"{s.flag}: invalid {kind.__name__} value: {value!r}") from None
    if kind is int and isinstance(value, float) and number != value:
        raise MMLabError(f"{s.flag}: invalid int value: {value!r}")
    return number


def _controller_choice_or_error(value: Any) -> str:
    try:
        return _controller_choice(str(value))
    except argparse.ArgumentTypeError as exc:
        raise MMLabError(f"--controller: {exc}") from None
