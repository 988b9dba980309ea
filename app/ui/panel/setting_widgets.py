"""The panel's widget of each declared Setting (app.sim.settings): made, bounded, shown and read alike.

A Setting becomes a dropdown (choice), a log slider with a value box (log), or a slider per GUI
component (one for a scalar, or for a gain's scalar value; several for a vector such as the sensor
bias). Its range and options are registered with `Bounds` here, so the panel keeps no table of
ranges of its own: a new slider is one declared Scenario field (or a live `Setting(...)`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import viser

from app.sim.settings import Setting, tab_settings
from app.ui.widgets import Bounds, LogSlider


def _clip(value: float, lo: float, hi: float) -> float:
    return float(min(max(value, lo), hi))


class SettingWidget:
    """The widget(s) of one Setting in one panel."""

    def __init__(
        self, gui: viser.GuiApi, s: Setting, value: Any, bounds: Bounds, options: Sequence[str] | None = None
    ) -> None:
        self.setting, self.bounds = s, bounds
        self.options: tuple[str, ...] = tuple(options) if options is not None else s.options()
        hint = f"{s.help}{', ' + s.eq if s.eq else ''}."
        self.handles: list[Any] = []
        if s.kind == "choice":
            self.handles.append(
                bounds.choice(gui.add_dropdown(s.label, self.options, initial_value=value, hint=hint), self.options)
            )
        elif s.log:
            lo, hi = s.widget_range()
            self.handles.append(LogSlider(gui, s.label, lo, hi, self._scalars(value)[0], hint, bounds))
        else:
            lo, hi = s.widget_range()
            step = s.step if s.step is not None else (hi - lo) / 100
            for label, v in zip(s.widget_labels(), self._scalars(value), strict=False):
                handle = gui.add_slider(label, lo, hi, step, _clip(v, lo, hi), hint=hint)
                self.handles.append(bounds.range(handle, lo, hi))

    def _scalars(self, value: Any) -> list[float]:
        """The numbers the widgets show: a vector's components (a gain's first), or the value."""
        if self.setting.kind == "vector":
            values = [float(v) for v in value]
            return values[: max(1, len(self.setting.components))]
        return [float(value)]

    @property
    def inputs(self) -> list[Any]:
        """What a locked panel disables."""
        out: list[Any] = []
        for h in self.handles:
            out.extend(h.inputs if isinstance(h, LogSlider) else (h,))
        return out

    @property
    def css(self) -> list[str]:
        """Page CSS the widgets need (a log slider hides viser's own log10 box)."""
        return [h.hidden_box_css for h in self.handles if isinstance(h, LogSlider)]

    def read(self) -> Any:
        """The setting's value as the widgets hold it (a vector as a tuple)."""
        values = [h.value for h in self.handles]
        if self.setting.kind == "choice":
            return values[0]
        if self.setting.kind == "vector":
            return tuple(float(v) for v in values)
        return int(values[0]) if self.setting.kind == "int" else float(values[0])

    def show(self, value: Any) -> None:
        """Write a value into the widgets (clipped to the sliders' ranges) without echoing it back."""
        if self.setting.kind == "choice":
            self.bounds.write(self.handles[0], value)
            self.bounds.remember(self.handles[0])
            return
        for h, v in zip(self.handles, self._scalars(value), strict=False):
            if isinstance(h, LogSlider):
                h.set(v)
            else:
                lo, hi = self.setting.widget_range()
                self.bounds.write(h, _clip(v, lo, hi) if math.isfinite(v) else lo)
                self.bounds.remember(h)

    def on_change(
        self,
        fn: Callable[[Any], object],
        accept: Callable[[Any], bool],
        notify: Callable[[str], None],
    ) -> None:
        """Call fn(value) after the user changed any of the widgets, if `accept(widget)` passes."""
        for h in self.handles:
            if isinstance(h, LogSlider):
                h.on_change(lambda _v: fn(self.read()), accept, notify)
            else:

                def changed(event: Any, handle: Any = h) -> None:
                    if accept(getattr(event, "target", handle)):
                        fn(self.read())

                h.on_update(changed)


def add_tab_settings(
    gui: viser.GuiApi,
    tab: str,
    values: Callable[[Setting], Any],
    bounds: Bounds,
    options: dict[str, Sequence[str]] | None = None,
    skip: Sequence[str] = (),
    before: dict[str, Callable[[], object]] | None = None,
) -> dict[str, SettingWidget]:
    """The widgets of every Setting declared for `tab` (but `skip`), in declaration order, by field name.

    `before[name]()` is called just before the widget of `name` is made (a heading or a note).
    """
    options, before = options or {}, before or {}
    widgets: dict[str, SettingWidget] = {}
    for s in tab_settings(tab):
        if s.field in skip:
            continue
        if s.field in before:
            before[s.field]()
        widgets[s.field] = SettingWidget(gui, s, values(s), bounds, options.get(s.field))
    return widgets
