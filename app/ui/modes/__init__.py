"""The three classroom modes, one object each behind `Mode` (app.ui.panel.lock.MODES names them).

A mode owns who gets which simulation and which seat: open and presenter modes one session every
browser watches (presenter: each browser its own locked seat), lab mode a session per browser with
its waiting line, the class roll and the teacher's Class tab. It makes sessions (`app.ui.session`)
and seats (`panel.seat`) and imports the rooms below them (`panel`, `page`, `run`, `view`); only the
server imports it.

base.py          Mode (the interface AppServer talks to) and Stage (what every mode builds on)
shared.py        OpenMode and PresenterMode: one simulation every browser watches
open_notice.py   open mode's notice to a browser that joins a run already going
lab.py           LabMode: one simulation per browser, at most max_sims
waiting_line.py  WaitingLine: lab mode's browsers waiting for a free simulation
class_roll.py    ClassRoll: every seat admitted in this server's life, and what the teacher reads of each
class_view.py    the teacher's Class tab: every seat at a glance, the spotlight, leading the room
class_watch.py   ClassWatch: the one thread that samples every seat and refreshes the Class tabs
class_seats.py   what the Class tab does to a seat and asks of a room (here, or another process's: app.ui.hall)
"""

from __future__ import annotations

from collections.abc import Callable

from app.errors import ConfigError
from app.ui.modes.base import Mode, Stage
from app.ui.modes.lab import DEFAULT_MAX_SIMS, LabMode
from app.ui.modes.shared import OpenMode, PresenterMode, SharedMode
from app.ui.panel.lock import MODES

__all__ = [
    "DEFAULT_MAX_SIMS",
    "FACTORIES",
    "LabMode",
    "Mode",
    "OpenMode",
    "PresenterMode",
    "SharedMode",
    "Stage",
    "make_mode",
]


#: name -> the mode, made from the options that apply to it (passcode: presenter and lab, max_sims: lab).
FACTORIES: dict[str, Callable[[str | None, int | None], Mode]] = {
    "open": lambda passcode, max_sims: OpenMode(),
    "presenter": lambda passcode, max_sims: PresenterMode(passcode),
    "lab": lambda passcode, max_sims: LabMode(max_sims, passcode),
}
assert tuple(FACTORIES) == MODES


def make_mode(name: str, *, passcode: str | None = None, max_sims: int | None = None) -> Mode:
    """The mode called `name` (a ConfigError lists the modes)."""
    if name not in FACTORIES:
        raise ConfigError(f"unknown mode {name!r}; choose one of {list(MODES)}")
    if max_sims is not None and max_sims < 1:
        raise ConfigError(f"max_sims must be >= 1, got {max_sims}")
    return FACTORIES[name](passcode, max_sims)
