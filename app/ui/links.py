"""Links that open the app on a scenario: `?lesson=5`, `?controller=none&kf=0.001` (class UX, issue B4).

A link's parameters are the run options without their dashes (the same names as `mm-lab sweep
--vary`), plus `lesson`. They arrive from a browser, so they are parsed like any other input: each
value through its Setting's validation, a bad one ignored with a notice naming it, nothing ever
executed or used as a path. Pure functions; the panel applies the result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import parse_qsl, quote, urlencode

from app.errors import ConfigError
from app.sim.scenario import Scenario
from app.sim.settings import CLI_SETTINGS, Setting, by_flag

#: Longest query string read [characters]; anything longer is refused whole.
MAX_QUERY = 2000
#: Link parameters that are not scenario settings.
LESSON_KEY = "lesson"


@dataclass(frozen=True)
class Link:
    """What a link asks for: scenario changes, a lesson, and a notice per parameter it ignored."""

    changes: dict[str, Any] = field(default_factory=dict)
    lesson: str | None = None
    notices: tuple[str, ...] = ()

    @property
    def empty(self) -> bool:
        """Nothing to apply."""
        return not self.changes and self.lesson is None


def _value(s: Setting, text: str) -> Any:
    """One parameter's text as its Setting's value (ValueError when it is not one)."""
    if s.kind == "choice":
        return text
    if s.kind == "int":
        return int(text)
    if s.kind == "vector":
        values = tuple(float(v) for v in text.split(","))
        if not all(math.isfinite(v) for v in values):
            raise ValueError(text)
        return values
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(text)
    return value


def parse_link(query: str, base: Scenario) -> Link:
    """The Link a query string ('?a=1&b=2' or 'a=1&b=2') describes, checked against `base`."""
    query = query.lstrip("?")
    if len(query) > MAX_QUERY:
        return Link(notices=(f"link ignored: longer than {MAX_QUERY} characters",))
    changes: dict[str, Any] = {}
    notices: list[str] = []
    lesson: str | None = None
    for key, text in parse_qsl(query, keep_blank_values=True):
        if key == LESSON_KEY:
            lesson = text
            continue
        try:
            s = by_flag(key)
        except ConfigError:
            notices.append(f"link: unknown parameter {key!r} ignored")
            continue
        try:
            value = _value(s, text)
            base.replace(**{**changes, s.field: value})  # validated together with what came before
        except (ValueError, ConfigError) as exc:
            reason = str(exc) if isinstance(exc, ConfigError) else f"not a value for {s.label}"
            notices.append(f"link: {key}={text!r} ignored ({reason})")
            continue
        changes[s.field] = value
    return Link(changes, lesson, tuple(notices))


def link_query(scenario: Scenario, lesson: str | None = None, base: Scenario | None = None) -> str:
    """The query string that reopens `scenario` (only what differs from `base`, default the paper's)."""
    base = base or Scenario()
    params: list[tuple[str, str]] = [(LESSON_KEY, lesson)] if lesson else []
    for s in CLI_SETTINGS:
        value = getattr(scenario, s.field)
        if value == getattr(base, s.field) or value is None or s.flag is None:
            continue
        if isinstance(value, float) and math.isinf(value):
            continue
        text = (
            ",".join(f"{v:.12g}" for v in value)
            if isinstance(value, tuple)
            else f"{value:.12g}"
            if isinstance(value, float)
            else str(value)
        )
        params.append((s.flag.lstrip("-"), text))
    return "?" + urlencode(params, quote_via=quote, safe=",") if params else ""
