"""Setting: what one setting means and may hold, and `declare`, which puts one on a dataclass field.

A setting is declared once, on the field that holds it (`Scenario` in app.sim.scenario): its default
is the field's, its label, unit, ranges, flag, tab and help are the `Setting` in the field's metadata.
`declared(cls)` reads them back, each named after its field; app.sim.settings collects the registry
that the Scenario's validation, the CLI, the links and the panel are made from.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from app.errors import ConfigError

Kind = Literal["float", "int", "choice", "vector"]
Scope = Literal["scenario", "live"]


@dataclass(frozen=True)
class Setting:
    """One setting: what it means, what it may hold, and how the CLI and the GUI show it."""

    field: str  #: Scenario field (or live-app knob) name; `declare` leaves it to the field's name
    label: str  #: short label in the paper's notation (GUI, error messages)
    help: str  #: one line: what it does
    kind: Kind = "float"
    unit: str = ""  #: SI unit, "" when dimensionless
    lo: float = -math.inf  #: smallest valid value (each component for vectors)
    hi: float = math.inf  #: largest valid value
    lo_open: bool = False  #: lo itself is invalid (a value must be > lo)
    allow_inf: bool = False  #: +inf is a valid value (e.g. no torque limit)
    sizes: tuple[int, ...] = ()  #: vectors: the lengths allowed (1 = a scalar x identity)
    optional: bool = False  #: None is valid (vectors)
    choices: Callable[[], Sequence[str]] | None = None  #: choice settings: the valid values
    cli_choices: Callable[[], Sequence[str]] | None = None  #: if the CLI offers fewer (no live drag headless)
    flag: str | None = None  #: CLI option, e.g. "--force-x"; None: not on the command line
    metavar: str | Sequence[str] | None = None
    cli_help: str | Callable[[], str] = ""  #: extra CLI help after the generated text (a callable: made per parser)
    tab: str | None = None  #: GUI tab; None: not in the panel
    gui_range: tuple[float, float] | None = None  #: slider range when narrower than [lo, hi]
    step: float | None = None  #: slider step (linear sliders)
    log: bool = False  #: log-scale slider
    components: tuple[str, ...] = ()  #: vectors in the GUI: one slider per label (default: one, the scalar)
    eq: str = ""  #: the paper's equation, e.g. "Eq. (34)"
    scope: Scope = "scenario"

    @property
    def unit_suffix(self) -> str:
        """' [unit]' or ''."""
        return f" [{self.unit}]" if self.unit else ""

    def options(self) -> tuple[str, ...]:
        """The valid values of a choice setting."""
        return tuple(self.choices()) if self.choices else ()

    def widget_range(self) -> tuple[float, float]:
        """The GUI slider's range."""
        if self.gui_range is not None:
            return self.gui_range
        if not (math.isfinite(self.lo) and math.isfinite(self.hi)):
            raise ConfigError(f"setting {self.field} needs a gui_range for its slider")
        return (self.lo, self.hi)

    def widget_labels(self) -> tuple[str, ...]:
        """One GUI label per widget: a vector's components, or the label itself."""
        return self.components or (self.label + self.unit_suffix,)

    def describe_range(self) -> str:
        """The valid range in words, for error messages and --help."""
        lo = ("> " if self.lo_open else ">= ") + f"{self.lo:g}" if math.isfinite(self.lo) else ""
        hi = f"<= {self.hi:g}" if math.isfinite(self.hi) else ""
        return " and ".join(p for p in (lo, hi) if p)

    def check(self, value: Any) -> None:
        """Raise a ConfigError naming the setting when `value` is not valid for it."""
        if self.kind == "choice":
            if value not in self.options():
                raise ConfigError(f"unknown {self.field} {value!r}; choose one of {list(self.options())}")
            return
        if self.kind == "vector":
            if value is None and self.optional:
                return
            values = tuple(value) if isinstance(value, (tuple, list)) else None
            if values is None or (self.sizes and len(values) not in self.sizes):
                sizes = " or ".join(str(n) for n in self.sizes)
                raise ConfigError(f"{self.field} needs {sizes} values, got {value!r}")
            for v in values:
                self._check_number(v)
            return
        if self.kind == "int" and (isinstance(value, bool) or not isinstance(value, int)):
            raise ConfigError(f"{self.field} must be a whole number, got {value!r}")
        self._check_number(value)

    def _check_number(self, value: Any) -> None:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{self.field} must be a number, got {value!r}")
        if math.isnan(value) or (math.isinf(value) and not (self.allow_inf and value > 0)):
            raise ConfigError(f"{self.field} must be finite, got {value}")
        too_low = value <= self.lo if self.lo_open else value < self.lo
        if too_low or value > self.hi:
            raise ConfigError(f"{self.field} must be {self.describe_range()}{self.unit_suffix}, got {value:g}")


#: The key of a field's Setting in its metadata.
SETTING_KEY = "mm_lab_setting"


def declare(default: Any, label: str, help: str, **kw: Any) -> Any:
    """A dataclass field with its default and its Setting (`Setting`'s keywords; named after the field).

    Example: ``force_x: float = declare(50.0, "F_x", "F_0 x component", unit="N", flag="--force-x")``.
    A mutable default (a list, a dict) is not a setting's; tuples and numbers are.
    """
    return dataclasses.field(default=default, metadata={SETTING_KEY: Setting("", label, help, **kw)})


def declared(cls: type) -> tuple[Setting, ...]:
    """The Settings declared on a dataclass's fields (`declare`), in field order, each named after its field."""
    return tuple(
        dataclasses.replace(f.metadata[SETTING_KEY], field=f.name)
        for f in dataclasses.fields(cls)
        if SETTING_KEY in f.metadata
    )
