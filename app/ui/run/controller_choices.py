"""The controllers a session offers: the four built-ins and the controller files the command line named.

A dropdown shows a file as its `name` and file name ("my force estimator (my_theorem2.py)"); the
scenario holds the file's path. Only the labels travel to the browser and back: a label is mapped
to a path here, among the files trusted at start-up (`app.sim.controller_files.trust`), so nothing a
browser sends is ever used as a path. Every file `serve --controller` named is offered (`offer`).
A file's label follows its `name` across reloads; a dropdown is given the new options by `refresh`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from app.control.controllers import CONTROLLERS, is_controller_file
from app.errors import ConfigError
from app.sim.controller_files import ControllerFile, offered, trusted
from app.sim.scenario import Scenario
from app.ui.literal import literal, literal_code


def controller_markdown(name: str) -> str:
    """What the chosen controller knows and adapts."""
    spec = CONTROLLERS[name]
    force = {0: "F̂ = 0 (no compensation)", 1: "F̂ = force sensor reading", 2: "F̂ adapted, Eq. (34)/(44)"}
    psi = "Ψ̂ adapted, Eq. (45)" if spec.adapts_parameters else "Ψ = nominal URDF values"
    return f"**{spec.title}** — {spec.equations}  \n{force[int(spec.force_source)]}; {psi}"


class ControllerChoices:
    """Built-in names and controller files: labels for the dropdowns, and back to scenario values."""

    def __init__(self, files: Sequence[ControllerFile] = (), shown: Sequence[str] = ()) -> None:
        self.files = tuple(files)
        self.shown = tuple(shown)  #: controller files a recording names, shown but never loaded

    @classmethod
    def for_scenario(cls, scenario: Scenario) -> ControllerChoices:
        """The built-ins, the scenario's controller file if it names one (it must be trusted), the offered files."""
        files = [trusted(scenario.controller)] if is_controller_file(scenario.controller) else []
        return cls([*files, *(f for f in offered() if f not in files)])

    @classmethod
    def for_recording(cls, scenario: Scenario) -> ControllerChoices:
        """As `for_scenario`, but a recording's controller file that the command line did not name is
        only shown (the replay runs nothing; a live run of it is refused)."""
        try:
            return cls.for_scenario(scenario)
        except ConfigError:  # not trusted
            return cls([], shown=[scenario.controller])

    def file_for(self, value: str) -> ControllerFile | None:
        """The offered file a scenario's controller value names, or None (a built-in, or unknown)."""
        for file in self.files:
            if str(file.path) == value:
                return file
        return None

    def label(self, value: str) -> str:
        """What a dropdown shows for a scenario's controller value."""
        file = self.file_for(value)
        if file is None:
            return f"{Path(value).name} (recorded, not loaded)" if value in self.shown else value
        return f"{file.name} ({file.path.name})"

    def labels(self) -> tuple[str, ...]:
        """The controller dropdown's options: the built-ins, then the files (and a recording's, shown)."""
        return (*CONTROLLERS, *(self.label(str(f.path)) for f in self.files), *map(self.label, self.shown))

    def value(self, label: str) -> str:
        """The scenario's controller value of a dropdown label (built-in name or trusted path)."""
        for file in self.files:
            if self.label(str(file.path)) == label:
                return str(file.path)
        for value in self.shown:
            if self.label(value) == label:
                return value  # untrusted: a Simulation refuses to run it
        return label

    def markdown(self, value: str) -> str:
        """What the chosen controller knows and adapts (a file: its name, path and load state)."""
        file = self.file_for(value)
        if file is None and value in self.shown:
            return (
                f"**a controller file**, {literal_code(value)}: the recording ran it. It is shown, not loaded: "
                "mm-lab runs a controller file only when its command line names it (`--controller`)."
            )
        if file is None:
            return controller_markdown(value)
        state = "loaded" if file.current is not None else "**does not load** (see the status line)"
        return (
            f"**{literal(file.name)}** — your file {literal_code(str(file.path))}, {state}  \n"
            "Saving the file reloads it and restarts the run at t = 0; the sliders' gains reach obs live."
        )

    def version(self) -> tuple[int, ...]:
        """The files' load counts: changes when any file was reloaded."""
        return tuple(f.version for f in self.files)


def refresh(dropdown: Any, labels: tuple[str, ...], bounds: Any) -> None:
    """Give a dropdown new options (a file's name changed) and tell the panel's `Bounds`."""
    if tuple(dropdown.options) != labels:
        dropdown.options = labels
    bounds.choice(dropdown, labels)


def reload_notice(files: Sequence[ControllerFile]) -> tuple[str, bool]:
    """The status-line notice after a reload: (text, is_warning)."""
    broken = [f for f in files if f.current is None]
    if broken:
        return (
            f"{broken[0].path.name} changed but does not load: the run is stopped until you fix and save it",
            True,
        )
    names = ", ".join(f"{f.path.name} ({f.name})" for f in files)
    return f"reloaded {names}: restarted at t = 0", False
