"""The lessons as a reader sees them: drawn equations, paragraph spacing, and a wide reading panel.

The control panel is ~350 px wide: fine for sliders, narrow for a page of derivation. *Reading
view* (Lessons tab) opens the lesson in a floating window of its own (viser's `add_panel`), wider
and in a larger font, that the reader can move, minimize or close; the 3D view and the charts stay
live around it. The style sheet travels inside the markdown (rehype keeps a <style> element), so
the Lessons tab and the reading panel get the same spacing wherever the markdown is drawn.
"""

from __future__ import annotations

from typing import Any

import viser

from app.lesson import Lesson
from app.ui.lessons.lesson_math import DISPLAY_CLASS, INLINE_CLASS, render_math

#: The reading panel's size when it opens [CSS px] (the reader can drag it wider).
READING_WIDTH, READING_HEIGHT = 720, 640

#: Narrowest opening width [CSS px]: on a small screen the panel reaches over the control panel (Close is on top).
MIN_WIDTH = 540

LESSON_CSS = f"""
.mmlab-lesson p {{ margin: 0 0 0.7em !important; line-height: 1.5; }}
.mmlab-lesson ul, .mmlab-lesson ol {{ margin: 0 0 0.7em !important; }}
.mmlab-lesson li {{ margin-bottom: 0.3em; line-height: 1.45; }}
.mmlab-lesson h3 {{ margin: 0.2em 0 0.6em !important; }}
.mmlab-lesson img.{INLINE_CLASS} {{ display: inline-block !important; max-width: none !important;
  margin: 0 0.08em !important; border-radius: 0 !important; object-fit: contain !important; }}
.mmlab-lesson img.{DISPLAY_CLASS} {{ display: block !important; max-width: 100% !important;
  object-fit: contain !important; margin: 0.5em auto 0.7em !important; border-radius: 0 !important; }}
.mmlab-reading p, .mmlab-reading li {{ font-size: 15.5px !important; }}
.mmlab-reading {{ padding: 0.2em 0.6em; max-width: 46em; }}
"""


def lesson_source(lesson: Lesson) -> str:
    """Title, text and the claim the lesson checks, as markdown (formulas still as `$...$`)."""
    return f"### {lesson.number}. {lesson.title}\n\n{lesson.text}\n\n**What you should see:** {lesson.claim}"


def lesson_page(markdown: str, reading: bool = False) -> str:
    """Lesson markdown with its formulas drawn, inside the element the style sheet spaces."""
    cls = "mmlab-lesson mmlab-reading" if reading else "mmlab-lesson"
    return f'<style>{LESSON_CSS}</style>\n<div class="{cls}">\n\n{render_math(markdown)}\n\n</div>'


class ReadingView:
    """The *Reading view* button (in the current container, just after `after`) and the floating panel it opens."""

    def __init__(self, gui: viser.GuiApi, after: Any = None) -> None:
        self.button = gui.add_button(
            "Reading view",
            icon=viser.Icon.BOOK,
            hint="Open the lesson in a wide window of its own (move it, minimize it or close it)",
            order=None if after is None else after.order + 0.5,
        )
        self.panel = gui.add_panel(visible=False)
        with self.panel.add_tab("Lesson", viser.Icon.BOOK):
            self.close_button = gui.add_button("Close reading view", icon=viser.Icon.X)
            self.text = gui.add_markdown("")
        self.lesson: Lesson | None = None
        self.button.on_click(lambda event: self.open(_canvas_width(event)))
        self.close_button.on_click(lambda _: self.close())

    @property
    def is_open(self) -> bool:
        """Whether the reading panel shows."""
        return bool(self.panel.visible)

    def open(self, canvas_width: float | None = None) -> None:
        """Show the reading panel expanded, its right edge at the 3D view's (it may reach over the charts)."""
        width = READING_WIDTH if canvas_width is None else min(READING_WIDTH, max(MIN_WIDTH, canvas_width - 40))
        self.panel.visible = True
        self.panel.float(x=-12, y=12, width=width, height=READING_HEIGHT)
        self.panel.expand()

    def close(self) -> None:
        """Hide the reading panel (the Lessons tab keeps the text)."""
        self.panel.visible = False

    def show(self, lesson: Lesson | None) -> None:
        """Put this lesson in the reading panel (once per change: the markdown is ~100 kB of SVG)."""
        if lesson is self.lesson:
            return
        self.lesson = lesson
        self.text.content = (
            lesson_page(lesson_source(lesson), reading=True)
            if lesson is not None
            else "Choose a lesson in the Lessons tab: its text shows here."
        )


def _canvas_width(event: Any) -> float | None:
    """Width of the clicking browser's 3D view [CSS px], when it has reported its camera."""
    client = getattr(event, "client", None)
    try:
        width = float(client.camera.image_width) if client is not None else 0.0
    except (AttributeError, TypeError, ValueError):
        return None
    return width if width > 0 else None
