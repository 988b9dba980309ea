"""Text from files, links and students is text (issue 17, item 4): `app.ui.literal` and where it is used.

A corpus of markdown and HTML payloads goes through `literal`; a CommonMark renderer (markdown-it,
with raw HTML on, as viser's) must make nothing of it but text, and the text must read back as the
payload. The status line, the replay box and the controller box carry a recording's strings that way.
tests/test_browser_text.py shows the same payloads in a real page.
"""

from __future__ import annotations

import dataclasses
import html
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.sim.recorder import COLUMNS, Recording
from app.sim.recording_io import SavedRun
from app.sim.scenario import Scenario
from app.ui.literal import literal, literal_code
from app.ui.panel.status import replay_head, status_markdown
from app.ui.run.controller_choices import ControllerChoices
from app.ui.run.snapshot import Snapshot

markdown_it = pytest.importorskip("markdown_it")

#: What a hostile CSV, controller `name`, link or file name could hold.
PAYLOADS: tuple[str, ...] = (
    "![x](https://host.example/p.png)",
    "![x](http:host.example)",
    "[a](https://host.example/phish)",
    "[a][r]\n\n[r]: https://host.example",
    "<https://host.example/auto>",
    "see https://host.example/auto and www.host.example and me@host.example",
    "*em* _em_ **strong** __strong__ ~~del~~",
    "a `code` span and a ` lone backtick",
    "``double`` and ```fence```",
    "<img src=https://host.example/i.png>",
    "<script>fetch('https://host.example')</script>",
    '<a href="https://host.example">x</a>',
    "<style>body{background:url(https://host.example/b)}</style>",
    "&lt;img&gt; &amp; &#x3C;b&#x3E; &copy;",
    "# heading",
    "- item\n- item",
    "1. one\n2) two",
    "| a | b |\n|---|---|\n| c | d |",
    "> quote",
    "line one\n\n    indented code\nline two\r\nthree\u2028four",
    "trailing backslash \\",
    "hard  \nbreak",
    "---",
    "footnote[^1]\n\n[^1]: https://host.example",
    "$x^2$ {curly} ~tilde~ =equals= +plus+",
    "nul\x00 bell\x07 rtl\u202eoverride",
    "my_force_estimator (05_force_estimation.py)",
)


def _render(markdown: str) -> str:
    """CommonMark with raw HTML and tables/strikethrough, as GitHub's (autolinks: see the browser test)."""
    md = markdown_it.MarkdownIt("commonmark", {"html": True}).enable(["table", "strikethrough"])
    return str(md.render(markdown))


def _shown(text: str) -> str:
    """What a reader sees of a literal payload: its whitespace runs as one space, hidden characters as U+FFFD."""
    text = re.sub("[\x00-\x08\x0e-\x1b\x7f-\x84\x86-\x9f\u202a-\u202e\u2066-\u2069]", "\ufffd", text)
    return " ".join(text.split())


@pytest.mark.parametrize("payload", PAYLOADS)
def test_a_payload_renders_as_one_paragraph_of_its_own_text(payload: str) -> None:
    rendered = _render(literal(payload)).strip()
    assert rendered.startswith("<p>") and rendered.endswith("</p>")
    inner = rendered[len("<p>") : -len("</p>")]
    tags = set(re.findall(r"<\s*/?\s*([A-Za-z][A-Za-z0-9]*)", inner))
    assert tags <= {"wbr"}, f"{payload!r} made {tags}"
    assert html.unescape(inner.replace("<wbr>", "")) == _shown(payload)


@pytest.mark.parametrize("payload", PAYLOADS)
def test_in_code_and_inside_the_apps_own_markup_it_stays_text(payload: str) -> None:
    rendered = _render(f"**Replay of {literal(payload)}** · {literal_code(payload)} · *end*")
    tags = re.findall(r"<\s*/?\s*([A-Za-z][A-Za-z0-9]*)", rendered)
    assert set(tags) <= {"code", "em", "p", "strong", "wbr"}, f"{payload!r} made {set(tags)}"
    assert tags.count("strong") == 2 and tags.count("code") == 2 and tags.count("em") == 2  # the app's only


@given(st.text(max_size=80))
def test_any_text_reads_back_and_opens_nothing(text: str) -> None:
    rendered = _render(literal(text)).strip()
    inner = rendered.removeprefix("<p>").removesuffix("</p>")
    assert set(re.findall(r"<\s*/?\s*([A-Za-z][A-Za-z0-9]*)", inner)) <= {"wbr"}
    assert html.unescape(inner.replace("<wbr>", "")) == _shown(text)


def _saved_run(status: str, message: str, name: str) -> SavedRun:
    scenario = Scenario(duration=1.0)
    rows = np.zeros((3, len(COLUMNS)))
    rows[:, 0] = (0.0, 0.01, 0.02)
    rows[:, COLUMNS.index("theta_2")] = 1.0  # a bent arm: no warning on the status line
    rec = Recording(rows, scenario.to_dict(), status, message)
    return SavedRun(rec, scenario, name)


def _replay_snapshot(run: SavedRun) -> Snapshot:
    row = run.recording.data[0]
    return Snapshot(
        t=0.0,
        row=row,
        scenario=run.scenario,
        paused=True,
        stop=None,
        speed=1.0,
        rtf=0.0,
        generation=0,
        psi_true=np.ones(8),
        drag_handle=None,
        error="a ![err](https://host.example/e) error",
        replay=run,
    )


def test_the_status_line_shows_a_recordings_status_message_and_name_as_text() -> None:
    payload = "![x](https://host.example/p) [a](https://host.example) `x"
    run = _saved_run("diverged", payload, f"/data/{payload.replace('/', '_')}.csv")
    snap = _replay_snapshot(run)
    line = status_markdown(snap, np.array([[-3.0, 3.0], [-3.0, 3.0]]), notice=f"sent {payload}")
    rendered = _render(line)
    assert "<img" not in rendered and "<a " not in rendered and "<code>" not in rendered
    assert rendered.count("<strong>") == 1  # the app's own "**‖ Replay paused**"
    text = html.unescape(re.sub(r"<[^>]+>", "", rendered))
    assert text.count(payload) == 2 and "![err](https://host.example/e)" in text  # status+message, notice; error
    assert payload.replace("/", "_") in html.unescape(re.sub(r"<[^>]+>", "", _render(replay_head(snap))))


def test_a_recorded_controller_files_path_and_a_files_name_show_as_text() -> None:
    path = "/tmp/x`](https:__host.example)_*.py"
    choices = ControllerChoices([], shown=[path])
    rendered = _render(choices.markdown(path))
    assert "<a " not in rendered and "<em>" not in rendered
    assert re.search(r"<code>(.*?)</code>", rendered) is not None
    code = html.unescape(re.sub(r"<[^>]+>", "", re.findall(r"<code>(.*?)</code>", rendered)[0]))
    assert code == path  # the whole path in one code element, its backtick included


def test_a_reload_notice_beside_a_stop_says_the_run_stopped_again() -> None:
    """A reloaded file that fails at once: the status line reads in one order (reloaded, restarted, stopped)."""
    from app.sim.simulation import StopReason
    from app.sim.student_loop import CONTROLLER_STATUS_NAME

    stop = StopReason(CONTROLLER_STATUS_NAME, 0.0, "raised ZeroDivisionError at t = 0.000 s")
    snap = Snapshot(
        t=0.0, row=np.zeros(len(COLUMNS)), scenario=Scenario(), paused=True, stop=stop, speed=1.0, rtf=0.0,
        generation=1, psi_true=np.ones(8), drag_handle=None, error=None,
    )  # fmt: skip
    limits = np.array([[-3.0, 3.0], [-3.0, 3.0]])

    def text(s: Snapshot) -> str:
        return status_markdown(s, limits, notice="reloaded my.py (my): restarted at t = 0").replace("\\", "")

    assert "restarted at t = 0, and it stopped again at t = 0.000 s (above)" in text(snap)
    assert text(dataclasses.replace(snap, stop=None, paused=False)).endswith("restarted at t = 0")
