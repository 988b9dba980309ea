"""The leaderboard as one offline HTML page: the ranked table and a bar chart (inline SVG, no network).

Every text from outside mm-lab (ids, file names, the reasons a run stopped) is HTML-escaped, so it
shows exactly as written; with `anonymise`, entries are `submission N` (N: the order they were named)
and reasons say "the file" for its path.
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from pathlib import Path

from app.leaderboard import Entry

_STYLE = """body{font:14px system-ui,sans-serif;margin:2em auto;max-width:60em;color:#222}
table{border-collapse:collapse;width:100%}th,td{padding:.3em .6em;border-bottom:1px solid #ddd;text-align:left}
td.n{text-align:right;font-variant-numeric:tabular-nums}tr.early td{color:#888}caption{text-align:left;color:#555}"""


def name_of(entry: Entry, anonymise: bool) -> str:
    """What the page calls an entry."""
    return f"submission {entry.index + 1}" if anonymise else entry.id


def _reason(entry: Entry, anonymise: bool) -> str:
    """Why a run stopped; anonymised, without the file's path."""
    if not anonymise or not entry.file:
        return entry.reason
    return entry.reason.replace(entry.file, "the file").replace(Path(entry.file).name, "the file")


def _number(value: float) -> str:
    return "—" if not math.isfinite(value) else f"{value:.4g}"


def _chart(entries: Sequence[Entry], metric: str, anonymise: bool) -> str:
    """Horizontal bars of the metric's mean for the entries that completed every run (best on top)."""
    done = [(name_of(e, anonymise), e.mean(metric)) for e in entries if math.isfinite(e.mean(metric))]
    if not done:
        return "<p>No submission completed every run.</p>"
    top = max(v for _, v in done) or 1.0
    row, width, label = 22, 420, 200
    bars = []
    for i, (name, value) in enumerate(done):
        y, w = i * row, max(1.0, width * value / top)
        bars.append(
            f'<text x="{label - 6}" y="{y + 15}" text-anchor="end">{html.escape(name[:32])}</text>'
            f'<rect x="{label}" y="{y + 3}" width="{w:.1f}" height="{row - 6}" fill="#4C72B0"/>'
            f'<text x="{label + w + 4:.1f}" y="{y + 15}">{_number(value)}</text>'
        )
    height = row * len(done)
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{label + width + 80}" height="{height}" '
        f'font-size="12" role="img" aria-label="mean {html.escape(metric)}">{"".join(bars)}</svg>'
    )


def page(
    entries: Sequence[Entry],
    metric: str,
    tie: str,
    title: str,
    scenarios: str,
    anonymise: bool,
    replays: dict[int, str] | None = None,
) -> str:
    """The whole page (entries ranked best first); `replays`: rank -> the relative path of its published run."""
    rows = []
    replays = replays or {}
    for rank, e in enumerate(entries, 1):
        link = f' · <a href="{html.escape(replays[rank])}">replay</a>' if rank in replays else ""
        n = len(e.metrics)
        cls = "" if e.completed == n else ' class="early"'
        rows.append(
            f"<tr{cls}><td class=n>{rank}</td><td>{html.escape(name_of(e, anonymise))}{link}</td>"
            f"<td class=n>{e.completed}/{n}</td><td class=n>{_number(e.mean(metric))}</td>"
            f"<td class=n>{_number(e.mean(tie))}</td><td>{html.escape(_reason(e, anonymise))}</td></tr>"
        )
    head = f"<tr><th>rank</th><th>submission</th><th>completed</th><th>{html.escape(metric)}</th>"
    head += f"<th>{html.escape(tie)} (ties)</th><th>why a run stopped</th></tr>"
    return (
        "<!doctype html><html lang=en><head><meta charset=utf-8>"
        "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; style-src 'unsafe-inline'\">"
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>"
        f"<h1>{html.escape(title)}</h1><p>{html.escape(scenarios)}. Ranked by the mean {html.escape(metric)} "
        "(lower is better); a submission that stops early ranks below every one that completes.</p>"
        f"{_chart(entries, metric, anonymise)}<table><caption>{len(entries)} submissions</caption>"
        f"{head}{''.join(rows)}</table></body></html>\n"
    )
