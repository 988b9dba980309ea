"""The Lessons tab: pick a lesson, read it, and the app loads its scenario (update + reset).

Lesson text is the project's own markdown (lessons/), never text a browser sent.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import viser

from app.errors import ConfigError
from app.lesson import Lesson
from app.sim.challenge import challenge_score
from app.ui.lessons.reading import lesson_page, lesson_source
from app.ui.run.commands import Commands
from app.ui.widgets import OPEN, Gate, set_value

_NONE = "(choose a lesson)"


def lesson_label(lesson: Lesson) -> str:
    """The dropdown entry of a lesson."""
    return f"{lesson.number}. {lesson.title}"


def lesson_markdown(lesson: Lesson) -> str:
    """Title, text and the claim the lesson checks, formulas drawn and paragraphs spaced (app.ui.lessons.reading)."""
    return lesson_page(lesson_source(lesson))


class LessonsView:
    """The widgets of the Lessons tab and the lesson now loaded."""

    def __init__(self, gui: viser.GuiApi, lessons: Sequence[Lesson], commands: Commands, gate: Gate = OPEN) -> None:
        self.lessons = list(lessons)
        self.commands = commands
        self.gate = gate
        self.current: Lesson | None = None
        self.controls: list[Any] = []  #: the inputs a locked panel disables
        self.last_score: float | None = None  #: the challenge score shown last (the class view reads it)
        self._labels = [lesson_label(lesson) for lesson in self.lessons]
        if not self.lessons:
            gui.add_markdown(
                "No lessons found. Lesson files live in `lessons/` (`NN_slug.py`, each defining "
                "`LESSON = Lesson(...)`); the app lists them here."
            )
            self.choice: viser.GuiDropdownHandle[str] | None = None
            self.text = gui.add_markdown("")
            return
        self.choice = gui.add_dropdown("lesson", (_NONE, *self._labels), initial_value=_NONE)
        self.previous = gui.add_button("Previous", icon=viser.Icon.ARROW_LEFT)
        self.next = gui.add_button("Next", icon=viser.Icon.ARROW_RIGHT)
        # The score above the text: a student dragging the handle reads it without scrolling.
        self.score = gui.add_markdown("")  #: the live challenge score of a lesson that has one
        self.text = gui.add_markdown("Choosing a lesson loads its settings and restarts the simulation at t = 0.")
        self.controls = [self.choice, self.previous, self.next]
        self._echo = False

        @self.choice.on_update
        @commands.guard
        def _(_: Any) -> None:
            if self._echo or self.choice is None:
                return
            if not gate.allowed():
                gate.refused()
                return
            value = self.choice.value
            if value in self._labels:
                self._load(self.lessons[self._labels.index(value)])
            else:  # not an option (only a hand-made message can send that): show the real one
                self.show(self.current)

        def step(delta: int) -> None:
            if gate.allowed():
                self.go(delta)
            else:
                gate.refused()

        self.previous.on_click(commands.guard(lambda _: step(-1)))
        self.next.on_click(commands.guard(lambda _: step(+1)))

    def update_score(self, rows: np.ndarray) -> None:
        """Show the challenge score of the loaded lesson (if it has one) for the rows since it was loaded."""
        score = getattr(self, "score", None)
        bound = self.current.challenge_bound if self.current is not None else None
        if score is None:
            return
        if bound is None:
            text = ""
        elif rows.ndim == 2 and rows.shape[0] > 0:
            result = challenge_score(rows, bound)
            self.last_score = result.score if result.pushed_time > 0 else None
            text = f"**{result.describe()}**"
        else:
            self.last_score = None
            text = "**Score: – (push the end-effector)**"
        if score.content != text:
            score.content = text

    def index(self) -> int:
        """Position of the current lesson (-1 when none is loaded)."""
        return -1 if self.current is None else self.lessons.index(self.current)

    def go(self, delta: int) -> None:
        """Load the previous (-1) or next (+1) lesson; past the first or the last, stay (no reload)."""
        if not self.lessons:
            return
        i = min(max(self.index() + delta, 0), len(self.lessons) - 1)
        if self.index() == -1 and delta < 0:
            i = 0
        if i == self.index():  # reloading would restart the run and lose a challenge's score
            where = "last" if delta > 0 else "first"
            self.commands.notify(f"lesson {self.lessons[i].number} is the {where} lesson", warning=False)
            return
        self.choose(self.lessons[i].slug)

    def choose(self, slug: str) -> Lesson:
        """Load the lesson with this slug (a ConfigError lists the known slugs)."""
        for lesson in self.lessons:
            if lesson.slug == slug:
                self._load(lesson)
                return lesson
        known = [lesson.slug for lesson in self.lessons]
        raise ConfigError(f"unknown lesson {slug!r}; choose one of {known}")

    def _load(self, lesson: Lesson) -> None:
        self.commands.load(lesson.scenario, lesson)
        self.show(lesson)
        self.commands.notify(f"lesson {lesson.number} loaded: {lesson.title}", warning=False)

    def show(self, lesson: Lesson | None) -> None:
        """Show `lesson` as the current one without loading it (another panel loaded it)."""
        if not self.lessons:
            return
        if lesson is self.current and (self.choice is None or self.choice.value == self._label(lesson)):
            return
        self.current = lesson
        self.text.content = (
            lesson_markdown(lesson)
            if lesson is not None
            else "Choosing a lesson loads its settings and restarts the simulation at t = 0."
        )
        if self.choice is not None and self.choice.value != self._label(lesson):
            self._echo = True
            try:
                set_value(self.choice, self._label(lesson))
            finally:
                self._echo = False

    def _label(self, lesson: Lesson | None) -> str:
        return _NONE if lesson is None else lesson_label(lesson)
