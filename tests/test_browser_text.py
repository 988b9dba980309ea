"""A recording's strings are text in a real page (issue 17, item 4; classroom rule 3).

`mm-lab serve --replay` of a CSV whose file name, status message, controller file path and
controller `name` hold markdown and HTML payloads, in headless Chromium: every request the page
makes is recorded and none leaves 127.0.0.1, no image, link, emphasis or code element is made
of a payload, and the page's text holds each payload as written.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import polling
import pytest
from chromium import app_page, require_chromium

from app.cli import main
from app.sim.recording_io import read_recording
from app.ui.server import AppServer, Rates

pytestmark = [pytest.mark.browser, pytest.mark.slow]

pytest.importorskip("playwright.sync_api")
require_chromium()

TIMEOUT = 40.0  # [s] SwiftShader on a loaded 2-core machine
read_page = functools.partial(polling.wait_for, timeout=TIMEOUT, poll=0.3)
#: Hosts the page may ask anything of: the server it came from.
LOCAL = {"127.0.0.1", "localhost"}
#: Every payload's marker words start "zz": no element the app makes holds them as its whole text.
STATUS = (
    "![zzimg](https://host.example/status.png) [zzlink](https://host.example/l) *zzem* _zzund_ `zzcode` "
    "<img src=https://host.example/raw.png> <a href=https://host.example>zzraw</a> https://host.example/auto "
    "www.host.example zz@host.example ~~zzdel~~ &amp; # | a | b |"
)
TITLE = "![zzctl](https://host.example/c.png) **zzstrong** `zz` <b>zzb</b>"
FILE_NAME = "![zzf](http:host.example) [zzfl](http:host.example) *zzfe*.csv"  # no '/': a file name
CONTROLLER = "/tmp/`](https://host.example)![zzp](https://host.example/p.png)_zzpath_.py"
PAYLOADS = (STATUS, TITLE, FILE_NAME, CONTROLLER)
#: Elements a payload could become. The app's own may wrap a whole payload (the file name in bold);
#: one made *from* a payload holds only part of it, or points at its host.
MARKUP = "img, a, em, strong, code, del, b, h1, h2, table, li, blockquote, pre, script, style, iframe, link"
MADE_FROM_PAYLOAD_JS = """([sel, payloads]) => [...document.querySelectorAll(sel)].filter(e => {
  if ([...e.attributes].some(a => a.value.includes('host.example'))) return true;
  const text = e.textContent.replace(/\\s+/g, ' ');
  const marked = ['SCRIPT', 'STYLE'].includes(e.tagName) ? text.includes('host.example') : /zz[a-z]/.test(text);
  return marked && !payloads.some(p => text.includes(p));
}).map(e => e.tagName + ': ' + e.outerHTML.slice(0, 160))"""


def _hostile_csv(folder: Path) -> Path:
    """A real run's rows under comment lines that carry the payloads."""
    source = folder / "run.csv"
    assert main(["run", "--duration", "1", "--controller", "estimated", "--out", str(source), "--quiet"]) == 0
    lines = source.read_text().split("\n")
    i = next(k for k, line in enumerate(lines) if line.startswith("# scenario: "))
    scenario = json.loads(lines[i][len("# scenario: ") :])
    scenario["controller"] = CONTROLLER
    lines[i] = "# scenario: " + json.dumps(scenario)
    j = next(k for k, line in enumerate(lines) if line.startswith("# status: "))
    lines[j] = f"# status: diverged: {STATUS}"
    lines.insert(j, f"# controller: {json.dumps(TITLE)} from {CONTROLLER}")
    out = folder / FILE_NAME
    out.write_text("\n".join(lines))
    return out


@pytest.fixture(scope="module")
def page(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Any, list[str]]]:
    """The replay in a page, every URL it requested (from before it loaded) collected."""
    run = read_recording(_hostile_csv(tmp_path_factory.mktemp("hostile")))
    lab = AppServer(port=0, lessons=[], rates=Rates(scene=5.0, plots=2.0, paths=0.5, status=4.0), replay=run)
    lab.start()
    requested: list[str] = []
    try:
        with app_page(lab, {"width": 1280, "height": 900}, TIMEOUT, requests=requested) as (p, _errors):
            yield p, requested
    finally:
        lab.stop()


def _text(page: Any) -> str:
    """The page's text, hidden tabs included, whitespace as one space."""
    return " ".join(str(page.evaluate("() => document.body.textContent")).split())


def test_the_payloads_are_shown_as_written(page: tuple[Any, list[str]]) -> None:
    p, _ = page
    text = read_page(lambda: STATUS in _text(p) and _text(p), what="the status message in the status line")
    for payload in PAYLOADS:
        assert payload in text, f"{payload!r} not shown as written"


def test_no_payload_became_markup(page: tuple[Any, list[str]]) -> None:
    p, _ = page
    read_page(lambda: "Replay paused" in _text(p) and "Replay of" in _text(p), what="the status line and replay box")
    made = p.evaluate(MADE_FROM_PAYLOAD_JS, [MARKUP, list(PAYLOADS)])
    assert made == [], made


def test_the_page_asks_nothing_of_any_other_host(page: tuple[Any, list[str]]) -> None:
    p, requested = page
    read_page(lambda: "Replay paused" in _text(p) and "Replay of" in _text(p), what="the status line and replay box")
    p.wait_for_timeout(1500)  # an image or a prefetch would be asked for by now
    outside = [url for url in requested if (urlsplit(url).hostname or "localhost") not in LOCAL]  # data: has none
    assert requested and outside == [], outside
