"""Equations in lesson markdown: `$...$` (inline) and `$$...$$` (display) drawn by matplotlib mathtext.

viser's markdown has no math, and a formula written as text wraps anywhere in a narrow panel. Each
formula becomes an <img> of an SVG (a data: URI, so nothing is fetched) sized in em, so it scales
with the text around it, sits on the text's baseline, and never breaks across lines. The alt text
is the formula's source. The markdown is the project's own (lessons/*.py), never a browser's.
"""

from __future__ import annotations

import base64
import functools
import html
import io
import re
import threading

#: The size formulas are laid out at [pt]; the <img> is then scaled in em, so only ratios matter.
BASE_PT = 12.0
#: Display formulas are this much larger than the text.
DISPLAY_SCALE = 1.15
#: Class names the page's style sheet (app.ui.lessons.reading.LESSON_CSS) gives formulas.
INLINE_CLASS, DISPLAY_CLASS = "mmlab-eq", "mmlab-eq-display"

_DISPLAY = re.compile(r"\$\$(.+?)\$\$", re.S)
_INLINE = re.compile(r"(?<![\\$])\$(?!\$)(.+?)(?<![\\$])\$(?!\$)", re.S)
#: mathtext's parser and matplotlib's rcParams are not thread-safe; seats render from several threads.
_LOCK = threading.Lock()


@functools.lru_cache(maxsize=512)
def formula_svg(tex: str) -> tuple[bytes, float, float, float]:
    """(SVG, width, height, depth below the baseline) of one mathtext formula; sizes in em."""
    from matplotlib import figure
    from matplotlib.font_manager import FontProperties
    from matplotlib.mathtext import MathTextParser

    prop = FontProperties(size=BASE_PT, math_fontfamily="dejavusans")
    with _LOCK:
        width, height, depth, _, _ = MathTextParser("path").parse(f"${tex}$", dpi=72, prop=prop)
        fig = figure.Figure(figsize=(width / 72.0, height / 72.0))
        fig.text(0, depth / height, f"${tex}$", fontproperties=prop, color="#1a1b1e")
        out = io.BytesIO()
        fig.savefig(out, format="svg", transparent=True, metadata={"Date": None}, dpi=72)
    svg = _minify(out.getvalue().decode("utf-8"))
    return svg, float(width) / BASE_PT, float(height) / BASE_PT, float(depth) / BASE_PT


def _minify(svg: str) -> bytes:
    """matplotlib's SVG without prolog, metadata, comments and layout whitespace (~half the bytes)."""
    svg = svg[svg.index("<svg") :]
    svg = re.sub(r"<metadata>.*?</metadata>|<!--.*?-->", "", svg, flags=re.S)
    svg = re.sub(r"\s*\n\s*", " ", svg)
    return re.sub(r">\s+<", "><", svg).encode("utf-8")


def formula_img(tex: str, display: bool = False) -> str:
    """One formula as an <img> tag; a formula mathtext cannot parse is shown as code instead."""
    tex = " ".join(tex.split())
    try:
        svg, width, height, depth = formula_svg(tex)
    except ValueError:
        return f"`{tex}`"
    scale = DISPLAY_SCALE if display else 1.0
    uri = "data:image/svg+xml;base64," + base64.b64encode(svg).decode("ascii")
    style = f"width:{width * scale:.3f}em;height:{height * scale:.3f}em;vertical-align:{-depth * scale:.3f}em"
    cls = DISPLAY_CLASS if display else INLINE_CLASS
    return f'<img class="{cls}" src="{uri}" alt="{html.escape(tex, quote=True)}" style="{style}">'


def render_math(markdown: str) -> str:
    """The markdown with every `$$...$$` and `$...$` replaced by its drawn formula."""
    markdown = _DISPLAY.sub(lambda m: formula_img(m.group(1), display=True), markdown)
    return _INLINE.sub(lambda m: formula_img(m.group(1)), markdown)


def plain_math(markdown: str) -> str:
    """The markdown with the formulas' dollar signs dropped (for a terminal or a search)."""
    return _INLINE.sub(lambda m: m.group(1), _DISPLAY.sub(lambda m: m.group(1), markdown))
