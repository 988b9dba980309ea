"""The classroom modes as objects: the registry, and lab mode's waiting line (with stand-in browsers)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, cast

import pytest

from app.errors import ConfigError
from app.ui.modes import DEFAULT_MAX_SIMS, LabMode, OpenMode, PresenterMode, make_mode
from app.ui.modes.waiting_line import WaitingLine
from app.ui.panel.lock import MODES


@dataclass
class Note:
    """A stand-in for a markdown handle."""

    content: str
    removed: bool = False

    def remove(self) -> None:
        self.removed = True


@dataclass
class Gui:
    notes: list[Note] = field(default_factory=list)

    def add_markdown(self, content: str) -> Note:
        self.notes.append(Note(content))
        return self.notes[-1]


@dataclass
class Browser:
    """A stand-in for viser's ClientHandle: an id and a GUI that takes markdown."""

    client_id: int
    gui: Gui = field(default_factory=Gui)

    @property
    def note(self) -> Note:
        return self.gui.notes[-1]


def test_every_mode_name_makes_its_object() -> None:
    assert [make_mode(name).name for name in MODES] == list(MODES)
    assert isinstance(make_mode("open"), OpenMode) and make_mode("open").passcode is None
    presenter = make_mode("presenter", passcode="2718")
    assert isinstance(presenter, PresenterMode) and presenter.passcode == "2718"
    assert len(make_mode("presenter").passcode or "") == 6  # a fresh random one
    lab = make_mode("lab", max_sims=3)
    assert isinstance(lab, LabMode) and lab.max_sims == 3 and make_mode("lab").sessions() == []
    assert cast(LabMode, make_mode("lab")).max_sims == DEFAULT_MAX_SIMS
    with pytest.raises(ConfigError, match=r"unknown mode 'class'; choose one of \['open', 'presenter', 'lab'\]"):
        make_mode("class")
    with pytest.raises(ConfigError, match="max_sims must be >= 1"):
        make_mode("lab", max_sims=0)


def test_the_waiting_line_tells_each_browser_its_place() -> None:
    line = WaitingLine(max_sims=2)
    a, b, c = Browser(1), Browser(2), Browser(3)
    for browser in (a, b, c):
        line.join(cast(Any, browser))
    assert len(line) == 3
    assert ["number 1" in a.note.content, "number 2" in b.note.content, "number 3" in c.note.content] == [True] * 3
    assert "at most **2**" in a.note.content
    line.leave(2)  # b closed its tab: c moves up
    assert len(line) == 2 and "number 2" in c.note.content
    first = line.pop()  # a seat freed up: a gets it, its note goes
    assert first is cast(Any, a) and a.note.removed and "number 1" in c.note.content
    line.join(cast(Any, a), first=True)  # a's session could not be built after all: back at the head
    assert "number 1" in a.note.content and "number 2" in c.note.content
    assert line.pop() is cast(Any, a) and line.pop() is cast(Any, c) and line.pop() is None
