"""Lessons readable: formulas drawn by mathtext (never broken across lines), spacing, the reading panel.

The first tests read the markdown the app sends; the browser test opens lesson 5 in a real page,
opens *Reading view* and measures what a reader sees (widths, line heights, margins).
Set MM_LAB_READING_SHOTS=DIR to keep its screenshots (1600x900 and 1024x768).
"""

from __future__ import annotations

import base64
import functools
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import polling
import pytest
from live_app import panel

from app.lesson import Lesson, lessons_dir, load_lesson_file
from app.sim.scenario import Scenario
from app.ui.lessons.lesson_math import DISPLAY_CLASS, INLINE_CLASS, formula_img, render_math
from app.ui.lessons.lessons_view import lesson_markdown
from app.ui.server import AppServer, Rates

LESSONS = sorted(lessons_dir().glob("[0-9][0-9]_*.py"))
IMG = re.compile(r'<img class="(mmlab-eq(?:-display)?)" src="data:image/svg\+xml;base64,([^"]+)" alt="([^"]*)"')
SHOTS = os.environ.get("MM_LAB_READING_SHOTS")


def n_formulas(text: str) -> int:
    """Formulas in lesson text: `$$...$$` (4 dollars each) and `$...$` (2)."""
    display = text.count("$$") // 2
    return display + (text.count("$") - 4 * display) // 2


@pytest.mark.parametrize("path", LESSONS, ids=lambda p: p.stem)
def test_every_formula_of_every_lesson_is_drawn(path: Path) -> None:
    lesson = load_lesson_file(path)
    formulas = n_formulas(lesson.text)
    md = lesson_markdown(lesson)
    body = md.split("</style>", 1)[1]
    assert "$" not in body, "a formula left as source"
    found = IMG.findall(body)
    assert len(found) == formulas and sum(c == DISPLAY_CLASS for c, _, _ in found) == lesson.text.count("$$") // 2
    for _, data, alt in found:
        svg = ET.fromstring(base64.b64decode(data))
        assert svg.tag.endswith("svg") and len(svg.findall(".//{http://www.w3.org/2000/svg}path")) > 0, alt
    assert '<div class="mmlab-lesson">' in md and ".mmlab-lesson p" in md  # the spacing rules travel along


def test_formulas_scale_with_the_text_and_sit_on_its_baseline() -> None:
    one = formula_img("x")
    frac = formula_img(r"\frac{a}{b}")
    sizes = {
        tag: [float(v) for v in re.findall(r"(-?[\d.]+)em", tag)] for tag in (one, frac)
    }  # width, height, vertical-align in em
    (w1, h1, v1), (_, h2, v2) = sizes[one], sizes[frac]
    assert 0.4 < w1 < 1.0 and 0.4 < h1 < 1.4 and -0.4 < v1 <= 0  # an x is about one letter
    assert h2 > 1.5 * h1 and v2 < v1  # a fraction is taller and reaches below the baseline
    display = formula_img("x", display=True)
    assert DISPLAY_CLASS in display and INLINE_CLASS + '"' in one
    assert float(re.findall(r"height:([\d.]+)em", display)[0]) == pytest.approx(1.15 * h1, rel=1e-2)


def test_a_formula_mathtext_cannot_read_stays_readable_as_code() -> None:
    assert render_math(r"a $\frac{1}$ b") == r"a `\frac{1}` b"
    assert render_math("no formula here") == "no formula here"


# -- in the browser ------------------------------------------------------------------------------
TIMEOUT = 40.0
wait_for = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.1)


@pytest.fixture(scope="module")
def browser() -> Iterator[tuple[AppServer, Any]]:
    sync_api = pytest.importorskip("playwright.sync_api")
    from chromium import launch_chromium, require_chromium

    require_chromium()
    lessons = [load_lesson_file(p) for p in LESSONS if p.name.startswith("05_")]
    lab = AppServer(
        Scenario(), port=0, lessons=lessons, rates=Rates(scene=10.0, plots=2.0, paths=1.0, status=3.0)
    ).start()
    try:
        with sync_api.sync_playwright() as pw:
            yield lab, launch_chromium(pw)
    finally:
        lab.stop()


def _metrics(page: Any, root: str) -> dict[str, Any]:
    """Width of the text column, formula images (loaded? lines tall?), paragraph margins, under `root`."""
    return dict(
        page.eval_on_selector(
            root,
            """r => { const lesson = r.querySelector('.mmlab-lesson');
              const p = lesson.querySelector('p'); const lh = parseFloat(getComputedStyle(p).lineHeight);
              const imgs = [...lesson.querySelectorAll('img.mmlab-eq, img.mmlab-eq-display')];
              return { width: lesson.getBoundingClientRect().width, lineHeight: lh,
                margin: parseFloat(getComputedStyle(p).marginBottom),
                loaded: imgs.filter(i => i.complete && i.naturalWidth > 0).length, count: imgs.length,
                tallest: Math.max(...imgs.map(i => i.getBoundingClientRect().height)) / lh,
                inline: imgs.filter(i => i.classList.contains('mmlab-eq'))
                            .every(i => getComputedStyle(i).display === 'inline-block') }; }""",
        )
    )


@pytest.mark.browser
@pytest.mark.slow
@pytest.mark.parametrize("size", [(1600, 900), (1024, 768)], ids=lambda s: f"{s[0]}x{s[1]}")
def test_reading_view_is_wider_with_drawn_formulas_and_spaced_paragraphs(
    browser: tuple[AppServer, Any], size: tuple[int, int]
) -> None:
    from chromium import close_notices

    lab, chromium = browser
    page = chromium.new_page(viewport={"width": size[0], "height": size[1]})
    try:
        page.goto(lab.urls()[0])
        page.get_by_role("tab", name="Lessons").click(timeout=TIMEOUT * 1000)
        close_notices(page)  # this machine's software-WebGL notice sits where the panel opens
        seat = panel(lab)
        seat.lessons.choose("force_estimation")
        lesson: Lesson = seat.lessons.current  # type: ignore[assignment]
        wait_for(lambda: page.locator(".mmlab-lesson").count() >= 1, what="the lesson text")
        page.get_by_role("button", name="Reading view", exact=True).click(timeout=TIMEOUT * 1000)
        wait_for(lambda: page.locator(".mmlab-reading").count() == 1, what="the reading panel")
        formulas = n_formulas(lesson.text)
        tab = wait_for(
            lambda: (m := _metrics(page, ".mmlab-lesson:not(.mmlab-reading) >> xpath=.."))["loaded"] == formulas and m,
            what="the tab's formulas drawn",
        )
        reading = wait_for(  # the panel opens, then takes its width: wait for both
            lambda: (
                (m := _metrics(page, ".mmlab-reading >> xpath=.."))["loaded"] == formulas
                and m["width"] >= min(1.2 * tab["width"], 600)
                and m
            ),
            what="the reading panel's formulas drawn at its width",
        )
        assert reading["count"] == tab["count"] == formulas
        assert reading["width"] >= min(1.2 * tab["width"], 600), (reading, tab)  # wider than the tab
        assert reading["inline"] and tab["inline"]  # formulas flow in the text, one piece each
        assert reading["tallest"] < 2.6 and tab["tallest"] < 2.6  # no formula wrapped onto two lines
        assert reading["margin"] >= 8 and tab["margin"] >= 8  # paragraphs spaced
        if SHOTS:
            Path(SHOTS).mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(Path(SHOTS) / f"reading_{size[0]}x{size[1]}.png"))
        page.get_by_role("button", name="Close reading view").click(timeout=TIMEOUT * 1000)
        wait_for(lambda: page.locator(".mmlab-reading").count() == 0, what="the reading panel closed")
    finally:
        page.close()
