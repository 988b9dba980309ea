"""`--vary NAME=…`: the names are `mm-lab run`'s scenario options without dashes, read from its parser.

Nothing here lists the options: they are whatever `add_scenario_options` adds, and a point's value
becomes that option's tokens parsed by the same parser, then the same `scenario_from_args`. So a
varied `kf=1e-3` means exactly `mm-lab run --kf 1e-3`.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import math
import re
from typing import NoReturn

from app.cli.scenario_options import add_scenario_options, scenario_from_args
from app.errors import ConfigError
from app.sim.scenario import Scenario
from app.sim.sweep_space import Axis, GridAxis, Point


class _RaisingParser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise ConfigError(message)


class ScenarioOptions:
    """The run parser's scenario options by name (`kf`, `force-x`, `lambda`, …) and the scenarios they make."""

    def __init__(self) -> None:
        self._parser = _RaisingParser(add_help=False)
        add_scenario_options(self._parser)
        self.actions: dict[str, argparse.Action] = {}
        for action in self._parser._actions:
            longs = [s for s in action.option_strings if s.startswith("--")]
            if longs:
                self.actions[longs[0][2:]] = action

    def check_name(self, name: str) -> argparse.Action:
        """The option a --vary name stands for; an unknown name lists the valid ones."""
        if name not in self.actions:
            raise ConfigError(f"--vary: unknown option {name!r}; choose one of {', '.join(self.actions)}")
        return self.actions[name]

    def check_axis(self, axis: Axis) -> Axis:
        """The axis, its values checked against its option (ranges only on single-number options)."""
        action = self.check_name(axis.name)
        if isinstance(axis, GridAxis):
            for value in axis.values:
                self.namespace(argparse.Namespace(), {axis.name: value})
            return axis
        if action.type not in (int, float) or action.choices is not None or action.nargs not in (None, "+"):
            raise ConfigError(f"--vary {axis.name}: LO:HI needs a numeric option; list its values: NAME=V1,V2,...")
        if action.type is int:
            if axis.log or not (axis.lo.is_integer() and axis.hi.is_integer()):
                raise ConfigError(f"--vary {axis.name}: a whole-number option takes an integer range LO:HI")
            return dataclasses.replace(axis, integer=True)
        return axis

    def namespace(self, base: argparse.Namespace, point: Point) -> argparse.Namespace:
        """The base options with the point's values parsed over them, as `mm-lab run` would."""
        ns = copy.copy(base)
        for name, value in point.items():
            action = self.actions[name]
            option = action.option_strings[-1]
            if action.nargs == 0:  # an on/off flag
                on = value.lower() in ("1", "true", "yes", "on")
                if not on and value.lower() not in ("0", "false", "no", "off"):
                    raise ConfigError(f"--vary {name}={value}: an on/off option takes true or false")
                tokens = [option] if on else []
                setattr(ns, action.dest, action.default)
            elif action.nargs is None:
                tokens = [option, value]
            else:
                tokens = [option, *value.split()]
            try:
                self._parser.parse_args(tokens, namespace=ns)
            except ConfigError as exc:
                raise ConfigError(f"--vary {name}={value}: {exc}") from None
        return ns

    def run(self, base: argparse.Namespace, point: Point) -> tuple[Scenario, str | None]:
        """The Scenario and URDF of one sweep point (the base options, the point's values over them)."""
        ns = self.namespace(base, point)
        ns.command = "run"  # a sweep's runs are headless runs (a live drag cannot be replayed)
        try:
            return scenario_from_args(ns), getattr(ns, "urdf", None)
        except ConfigError as exc:
            where = ", ".join(f"{k}={v}" for k, v in point.items())
            raise ConfigError(f"--vary {where}: {exc}" if point else str(exc)) from None

    def label(self, name: str) -> str:
        """An axis label from the option's help ('K_f: 1 or 2 values…' -> 'K_f (--kf)')."""
        text = re.split(r"[:,;(]", self.actions[name].help or "")[0].strip()
        return f"{text} (--{name})" if text and not text.startswith("default") else f"--{name}"

    def empty(self) -> argparse.Namespace:
        """Every scenario option unset (the paper's section 5)."""
        return self._parser.parse_args([])

    def paper_value(self, name: str, values: list[str]) -> float | str | None:
        """The paper's (section 5) value of an option, to mark on a figure; None if not one number/word.

        Found by which Scenario field the option changes, so it needs no table of defaults.
        """
        paper = Scenario().to_dict()
        for value in values:
            changed = self.run(self.empty(), {name: value})[0].to_dict()
            diff = [k for k in paper if changed[k] != paper[k]]
            if not diff:  # this value is the paper's
                return float(value) if _is_number(value) else value
            if len(diff) == 1:
                found = paper[diff[0]]
                if isinstance(found, (list, tuple)):
                    found = found[0] if len(found) == 1 else None
                if isinstance(found, (int, float)) and not isinstance(found, bool):
                    return float(found) if math.isfinite(found) else None
                return found if isinstance(found, str) else None
        return None


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def namespace_of(args: argparse.Namespace, options: ScenarioOptions) -> argparse.Namespace:
    """Only the scenario options of a parsed command line (the sweep's base)."""
    return argparse.Namespace(**{a.dest: getattr(args, a.dest, None) for a in options.actions.values()})
