"""MkDocs hook: the pages' `<!-- mm-lab ... -->` markers become what mm-lab's parsers print now."""

from __future__ import annotations

from typing import Any

from app.cli.reference import expand


def on_page_markdown(markdown: str, **_: Any) -> str:
    """Generate the CLI reference and synopses at build time (app/cli/reference.py), never by hand."""
    return expand(markdown)
