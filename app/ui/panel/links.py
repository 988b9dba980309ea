"""Links that open the app on a scenario: `?lesson=5`, `?controller=none&kf=0.001` (class UX, issue B4).

A link's parameters are the panel's settings by their CLI names without the dashes (the names of
`mm-lab sweep --vary`), plus `lesson` (its number or slug). They arrive from a browser, so they are
parsed like any other input: each value through its Setting's validation and the range its widget
offers, a controller only among the choices the server offers (a controller file by its label,
only when the server was started with it), a bad one ignored with a notice naming it, nothing ever
executed or used as a path. A link opens a scenario: the lesson's (or, without a lesson, the one
the server started with) with the link's changes on top, so a link holds only what differs from
that and reopens exactly what it was copied from. Pure functions; `app.ui.panel.link_panel` applies them.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any
from urllib.parse import parse_qsl, quote, urlencode, urlsplit

from app.errors import ConfigError
from app.lesson import Lesson
from app.sim.scenario import Scenario
from app.sim.settings import CLI_SETTINGS, Setting, by_flag
from app.ui.run.controller_choices import ControllerChoices

#: Longest query string read [characters]; anything longer is refused whole.
MAX_QUERY = 2000
#: Link parameters that are not scenario settings.
LESSON_KEY = "lesson"
#: A lab student's display name (`?name=Ada`): the seat reads it (app.ui.modes.lab), not the scenario.
NAME_KEY = "name"
#: viser's own parameter: its page adds `?websocket=ws://host/prefix/...` to its address whenever the app is
#: served under a path (behind Jupyter's proxy: app.notebook.proxy); the page already uses it, a link ignores it.
VISER_KEY = "websocket"
#: The settings a link may set: those the panel offers (not dt, duration, seed: no widget changes them live).
LINK_SETTINGS: tuple[Setting, ...] = tuple(s for s in CLI_SETTINGS if s.tab is not None and s.scope == "scenario")
#: What of a parameter's text a notice repeats (the status line is markdown: no link or emphasis from a link).
_ECHO = re.compile(r"[^A-Za-z0-9 .,+\-]")
#: What a page address may look like to be shown back as a link's base (scheme, host[:port], path).
_BASE = re.compile(r"^https?://[A-Za-z0-9.\-\[\]:]{1,260}(/[A-Za-z0-9._~\-/]{0,200})?$")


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


def _components(s: Setting) -> int:
    """How many numbers the panel's widget(s) of a vector setting hold (a gain's: one, the scalar)."""
    return max(1, len(s.components))


def _value(s: Setting, text: str, choices: ControllerChoices) -> Any:
    """One parameter's text as its Setting's value (ValueError/ConfigError when the panel would refuse it)."""
    if s.kind == "choice":
        options = choices.labels() if s.field == "controller" else s.options()
        if text not in options:  # said here: the Scenario's own message would repeat the text
            raise ConfigError(f"unknown {s.field}; choose one of {list(options)}")
        # a controller's label -> a built-in or a trusted file, never a path
        return choices.value(text) if s.field == "controller" else text
    if s.kind == "int":
        return int(text)
    values = tuple(float(v) for v in text.split(",")) if s.kind == "vector" else (float(text),)
    if s.kind == "vector" and len(values) != _components(s):
        raise ConfigError(f"{s.label} takes {_components(s)} number{'s' if _components(s) > 1 else ''}")
    lo, hi = s.widget_range()
    for v in values:
        if not math.isfinite(v):
            raise ValueError(text)
        if not lo <= v <= hi:
            raise ConfigError(f"outside {s.label}'s range {lo:g} to {hi:g}")
    return values if s.kind == "vector" else values[0]


def _link_setting(key: str) -> Setting | None:
    """The panel setting a link parameter names, or None."""
    try:
        s = by_flag(key)
    except ConfigError:
        return None
    return s if s in LINK_SETTINGS else None


def parse_link(query: str, base: Scenario, choices: ControllerChoices | None = None) -> Link:
    """The Link a query string ('?a=1&b=2' or 'a=1&b=2') describes, checked against `base`."""
    choices = choices or ControllerChoices()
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
        if key in (NAME_KEY, VISER_KEY):
            continue
        s = _link_setting(key)
        if s is None:
            notices.append(f"unknown parameter '{echo(key)}'")
            continue
        try:
            value = _value(s, text, choices)
            base.replace(**{**changes, s.field: value})  # validated together with what came before
        except (ValueError, ConfigError) as exc:
            reason = str(exc) if isinstance(exc, ConfigError) else f"not a value for {s.label}"
            notices.append(f"{key}='{echo(text)}' ({reason})")
            continue
        changes[s.field] = value
    return Link(changes, lesson, tuple(notices))


def echo(text: str) -> str:
    """A parameter's text as a notice repeats it: 40 characters at most, letters, digits and . , + - only."""
    return _ECHO.sub("?", text[:40]) + ("…" if len(text) > 40 else "")


def find_lesson(text: str, lessons: Sequence[Lesson]) -> Lesson | None:
    """The lesson a link names by number ('5') or slug ('force_estimation'), or None."""
    for lesson in lessons:
        if text.strip() in (str(lesson.number), lesson.slug):
            return lesson
    return None


@dataclass(frozen=True)
class LinkPlan:
    """What opening a link does: load `lesson` (if any), then change the settings to `target`."""

    lesson: Lesson | None
    target: Scenario
    changed: tuple[str, ...]  #: the fields the link set, for the notice
    ignored: tuple[str, ...]  #: one entry per parameter ignored, saying why

    def notice(self, closed: int | None = None) -> str:
        """One line: what was applied (`closed`: the number of the lesson it closed) and what was ignored."""
        applied = [f"lesson {self.lesson.number}"] if self.lesson is not None else []
        applied += [f"lesson {closed} closed (the link has none), restarted at t = 0"] if closed is not None else []
        applied += [_describe(self.target, f) for f in self.changed]
        text = "link: " + (", ".join(applied) if applied else "nothing applied")
        if self.ignored:
            text += "; ignored " + "; ".join(self.ignored)
        return text


def plan_link(
    query: str, lessons: Sequence[Lesson], start: Scenario, choices: ControllerChoices | None = None
) -> LinkPlan | None:
    """What a page's query asks for, checked (None: nothing): the lesson's scenario, or `start`, plus changes."""
    if not query.lstrip("?"):
        return None
    first = parse_link(query, start, choices)
    lesson = find_lesson(first.lesson, lessons) if first.lesson is not None else None
    link = parse_link(query, lesson.scenario, choices) if lesson is not None else first
    ignored = list(link.notices)
    if first.lesson is not None and lesson is None:
        numbers = f"{lessons[0].number} to {lessons[-1].number}" if lessons else "none on this server"
        ignored.insert(0, f"lesson='{echo(first.lesson)}' (no such lesson: {numbers})")
    base = lesson.scenario if lesson is not None else start
    return LinkPlan(lesson, base.replace(**link.changes), tuple(link.changes), tuple(ignored))


def _describe(sc: Scenario, name: str) -> str:
    """'K_f = 0.001' for a notice."""
    s = next(s for s in LINK_SETTINGS if s.field == name)
    value = getattr(sc, name)
    text = ", ".join(f"{v:g}" for v in value) if isinstance(value, tuple) else value
    return f"{s.label} = {text:g}" if isinstance(text, float) else f"{s.label} = {text}"


def differences(current: Scenario, target: Scenario) -> dict[str, Any]:
    """The fields of `target` that differ from `current` (what `Commands.change` is given)."""
    names = [f.name for f in fields(Scenario)]
    return {n: getattr(target, n) for n in names if getattr(target, n) != getattr(current, n)}


def _text(value: Any) -> str:
    """A value as a link writes it: floats in their shortest exact form, vectors comma-separated."""
    if isinstance(value, tuple):
        return ",".join(repr(float(v)) for v in value)
    return repr(float(value)) if isinstance(value, float) else str(value)


def link_query(
    scenario: Scenario,
    lesson: str | None = None,
    base: Scenario | None = None,
    choices: ControllerChoices | None = None,
) -> str:
    """The query string that reopens `scenario` (only what differs from `base`, default the paper's)."""
    base = base or Scenario()
    choices = choices or ControllerChoices()
    params: list[tuple[str, str]] = [(LESSON_KEY, lesson)] if lesson else []
    for s in LINK_SETTINGS:
        value = getattr(scenario, s.field)
        if value == getattr(base, s.field) or value is None or s.flag is None:
            continue
        if s.field == "controller":
            value = choices.label(value)  # a file by its label, never its path
        params.append((s.flag.lstrip("-"), _text(value)))
    return "?" + urlencode(params, quote_via=quote, safe=",") if params else ""


def link_name(query: str) -> str | None:
    """The display name a page's query gives (`?name=Ada`), as sent (app.ui.modes.class_roll cleans it), or None."""
    query = query.lstrip("?")
    if len(query) > MAX_QUERY:
        return None
    names = [text for key, text in parse_qsl(query, keep_blank_values=True) if key == NAME_KEY]
    return names[-1] if names else None


def page_address(href: str) -> tuple[str | None, str]:
    """(base, query) of the address a page reported: base 'http://host:port/' when it looks like one, else None."""
    if href.startswith("?") or not href:
        return None, href
    try:
        parts = urlsplit(href)
    except ValueError:
        return None, ""
    base = f"{parts.scheme}://{parts.netloc}{parts.path or '/'}"
    return (base if _BASE.match(base) else None), ("?" + parts.query if parts.query else "")
