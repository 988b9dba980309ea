"""Widget helpers of the control panel: checked inputs (`Bounds`) and the log-scale `LogSlider`.

Values arrive from the browser unchecked (viser casts the type, nothing else; a hand-made
websocket message can carry any number), so `Bounds` clamps numbers to a widget's range (the
clamped value is written back) and refuses non-finite numbers and unknown dropdown options.
"""

from __future__ import annotations

import math
import re
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol

import viser

_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
_FROM_SUPERSCRIPT = str.maketrans("⁻⁺⁰¹²³⁴⁵⁶⁷⁸⁹", "-+0123456789")
#: "5·10^-3", "10**-3", "5 x 10-3" (after superscripts became "^-3"): mantissa, power of ten.
_POWER_OF_TEN = re.compile(r"^(?:([0-9]*\.?[0-9]+)\s*[*x×·]\s*)?10\s*(?:\^|\*\*)\s*([-+]?[0-9]+)$")
#: Longest text a value box reads [characters] (a hand-made message can send any length).
VALUE_TEXT_MAX = 40


def set_value(handle: Any, value: Any) -> None:
    """handle.value = value (viser's generic property setter confuses mypy)."""
    handle.value = value


def fmt(value: float) -> str:
    """Three significant digits, scientific below 0.01."""
    return f"{value:.2g}" if abs(value) < 0.01 else f"{value:.3g}"


def box_text(value: float) -> str:
    """A value box's text: four significant digits (a typed 0.0015 shows as typed)."""
    return f"{value:.4g}"


def parse_number(text: str) -> float | None:
    """A number as a person types it: 0.001, 1e-3, 1E-3, 10^-3, 5·10⁻³, −2 (None if it is not one)."""
    if not isinstance(text, str) or len(text) > VALUE_TEXT_MAX:
        return None
    s = text.strip().replace("−", "-").replace(",", ".").replace(" ", "")
    s = re.sub(r"10([⁻⁺]?[⁰¹²³⁴⁵⁶⁷⁸⁹]+)$", lambda m: "10^" + m.group(1).translate(_FROM_SUPERSCRIPT), s)
    match = _POWER_OF_TEN.match(s)
    try:
        value = float(match.group(1) or 1.0) * 10.0 ** int(match.group(2)) if match else float(s)
    except (ValueError, OverflowError):
        return None
    return value if math.isfinite(value) else None


class Echo(threading.local):
    """Per-thread flag: widget writes made by `Panels.show` must not be sent back to the simulation."""

    muted = False

    @contextmanager
    def mute(self) -> Iterator[None]:
        """Widget writes inside this block are not sent back to the simulation."""
        previous = self.muted
        self.muted = True
        try:
            yield
        finally:
            self.muted = previous


class Bounds:
    """What each input may hold: a numeric range or a set of options; the last accepted value."""

    def __init__(self, echo: Echo) -> None:
        self._echo = echo
        self._rules: dict[int, tuple[float, float] | tuple[str, ...]] = {}
        self._good: dict[int, Any] = {}

    def range(self, handle: Any, lo: float, hi: float) -> Any:
        """`handle` holds a number in [lo, hi]."""
        self._rules[id(handle)] = (float(lo), float(hi))
        self._good[id(handle)] = handle.value
        return handle

    def choice(self, handle: Any, options: Sequence[str]) -> Any:
        """`handle` holds one of `options`."""
        self._rules[id(handle)] = tuple(str(o) for o in options)
        self._good[id(handle)] = handle.value
        return handle

    def accept(self, handle: Any) -> bool:
        """Check the value the browser sent: clamp it (True), or restore the last good one (False)."""
        rule = self._rules.get(id(handle))
        if rule is None:
            return True
        value = handle.value
        if rule and isinstance(rule[0], str):
            ok = isinstance(value, str) and value in rule
        else:
            lo, hi = float(rule[0]), float(rule[1])
            ok = isinstance(value, (int, float)) and math.isfinite(value)
            if ok and not lo <= value <= hi:
                self.write(handle, min(max(float(value), lo), hi))
        if not ok:
            self.write(handle, self._good[id(handle)])
            return False
        self._good[id(handle)] = handle.value
        return True

    def remember(self, handle: Any) -> None:
        """The server wrote this value itself: it is the one to restore."""
        if id(handle) in self._good:
            self._good[id(handle)] = handle.value

    def write(self, handle: Any, value: Any) -> None:
        """Set a widget without the write being taken for a user's change."""
        previous = self._echo.muted
        self._echo.muted = True
        try:
            set_value(handle, value)
        finally:
            self._echo.muted = previous


class LogSlider:
    """A slider over log10 of a positive setting, with a box that shows and takes the value itself.

    viser's slider has a number box of its own, which would show log10 of the setting: the page
    hides it (`hidden_box_css`) and a text box below the slider holds the value. Typing 0.001 or
    1e-3 there and pressing Enter sets exactly that value (the slider moves to its decade); a
    value outside [lo, hi] is refused with a notice and the box restored, never clamped.
    """

    def __init__(
        self, gui: viser.GuiApi, name: str, lo: float, hi: float, value: float, hint: str, bounds: Bounds | None = None
    ) -> None:
        self.name = name
        self.lo, self.hi = lo, hi
        self.bounds = bounds
        self._value = float(value)
        e_lo, e_hi = math.log10(lo), math.log10(hi)
        decades = range(math.ceil(e_lo - 1e-9), math.floor(e_hi + 1e-9) + 1)
        # Past 5 decades every other one is labelled: the labels would overlap (K_f spans 7).
        every = 2 if len(decades) > 5 else 1
        marks = tuple(
            (float(d), f"10{str(d).translate(_SUPERSCRIPT)}") if (d - decades[0]) % every == 0 else float(d)
            for d in decades
        )
        # A form: Enter in the box submits it (the box sends every keystroke; only Enter applies).
        self.form = gui.add_form(None)
        with self.form:
            self.handle = gui.add_slider(
                self._label(value),
                min=round(e_lo, 2),
                max=round(e_hi, 2),
                step=0.05,
                initial_value=self._exponent(value),
                marks=marks,
                hint=f"{hint} Log scale; type an exact value in the box below.",
            )
            self.box = gui.add_text(
                f"type {name}",
                box_text(value),
                hint=f"Type a value and press Enter, e.g. 0.001 or 1e-3 ({name} from {lo:g} to {hi:g}); "
                "a value outside that range is refused.",
            )
        if bounds is not None:
            bounds.range(self.handle, round(e_lo, 2), round(e_hi, 2))

    @property
    def inputs(self) -> tuple[Any, Any]:
        """The slider and the value box (a locked panel disables both)."""
        return self.handle, self.box

    @property
    def hidden_box_css(self) -> str:
        """CSS that hides viser's own number box beside this slider (it would show log10)."""
        return f'[id="{self.handle._impl.uuid}"] + .mantine-NumberInput-root {{ display: none !important; }}'

    def _exponent(self, value: float) -> float:
        value = min(max(value, self.lo), self.hi)
        return round(math.log10(value), 2)

    def _label(self, value: float) -> str:
        return f"{self.name} = {fmt(value)}"

    @property
    def value(self) -> float:
        """The setting: the value typed, or 10 ** slider value once the slider moved."""
        return self._value

    def set(self, value: float) -> None:
        """Show `value` (the slider clipped to its range, the box and the label exact)."""
        changed = float(value) != self._value
        self._value = float(value)
        set_value(self.handle, self._exponent(value))
        if self.bounds is not None:
            self.bounds.remember(self.handle)
        if changed:  # the same value again leaves the box alone: it may hold what the user is typing
            set_value(self.box, box_text(self._value))
        self.relabel()

    def relabel(self) -> None:
        """Show the current value in the label."""
        self.handle.label = self._label(self._value)

    def _show_typed(self, value: float) -> None:
        self._value = value
        if self.bounds is not None:
            self.bounds.write(self.handle, self._exponent(value))
            self.bounds.remember(self.handle)
        else:
            set_value(self.handle, self._exponent(value))
        self.relabel()

    def _restore_box(self) -> None:
        text = box_text(self._value)
        if self.bounds is not None:
            self.bounds.write(self.box, text)
        else:
            set_value(self.box, text)

    def on_change(
        self, fn: Callable[[float], object], accept: Callable[[Any], bool], notify: Callable[[str], None]
    ) -> None:
        """Call fn(value) when the user moves the slider or types a value, if `accept(widget)` passes."""

        @self.handle.on_update
        def _(_: Any) -> None:
            if not accept(self.handle):
                return
            self._value = float(10.0**self.handle.value)
            self.relabel()
            self._restore_box()
            fn(self._value)

        @self.form.on_submit
        def _(_: Any) -> None:
            if not accept(self.box):
                self._restore_box()
                return
            typed = self.box.value
            value = parse_number(typed)
            if value is None:
                notify(f"{self.name}: {str(typed)[:VALUE_TEXT_MAX]!r} is not a number (type e.g. 0.001 or 1e-3)")
            elif not self.lo <= value <= self.hi:
                notify(f"{self.name} = {value:g} refused: outside {self.lo:g} to {self.hi:g} (kept {fmt(self._value)})")
            else:
                self._show_typed(value)
                self._restore_box()
                fn(value)
                return
            self._restore_box()


@dataclass(frozen=True)
class Gate:
    """Who may change settings from this panel: `allowed()`, else `refused()` is called instead."""

    allowed: Callable[[], bool]
    refused: Callable[[], None]


OPEN = Gate(lambda: True, lambda: None)


class GuardedPanel(Protocol):
    """What `guarded` reads of a panel."""

    echo: Echo
    gate: Gate
    bounds: Bounds


@dataclass
class Inputs:
    """A panel's checks, handed to the parts it is made of before it exists: its echo, bounds and gate."""

    echo: Echo
    bounds: Bounds
    gate: Gate = OPEN


class Guard(Protocol):
    """What `guarded` needs of the commands: error capture and notices."""

    def guard(self, fn: Any) -> Any:
        """`fn` with its errors turned into notices."""
        ...

    def notify(self, message: str, warning: bool = True) -> None:
        """A notice on the status line."""
        ...


def guarded(p: GuardedPanel, commands: Guard, fn: Callable[..., object]) -> Callable[..., None]:
    """A settings callback: ignores echoes of `Panels.show`, asks the gate, checks the value, catches errors.

    For callbacks given a GuiEvent (on_update/on_click) the event's widget is checked by `Bounds`.
    """
    safe = commands.guard(fn)

    def call(*args: Any) -> None:
        if p.echo.muted:
            return
        if not p.gate.allowed():
            p.gate.refused()
            return
        target = getattr(args[0], "target", None) if args else None
        if target is not None and not p.bounds.accept(target):
            commands.notify(f"refused a value outside what {target.label!r} offers")
            return
        safe(*args)

    return call
