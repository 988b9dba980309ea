"""The command-line reference, generated from the argparse parsers (the docs' CLI page and synopses).

The docs site (`docs/hooks.py`, an MkDocs hook) replaces `<!-- mm-lab usage: CMD -->` by a
command's usage lines and `<!-- mm-lab reference -->` by every command's full `--help`, so a new
flag appears in the docs by itself and no page holds a hand copy of a parser.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
from collections.abc import Iterator

#: The width the docs' code blocks are printed at (argparse reads it from $COLUMNS).
WIDTH = 100

_MARKER = re.compile(r"<!-- mm-lab (usage: ([a-z-]+)|reference) -->")


@contextlib.contextmanager
def _columns(width: int) -> Iterator[None]:
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(width)
    try:
        yield
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old


def _subparsers() -> argparse._SubParsersAction:  # type: ignore[type-arg]
    from app.cli import build_parser

    return next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))


def subcommands() -> dict[str, argparse.ArgumentParser]:
    """Every `mm-lab` command's parser, in `--help` order."""
    return dict(_subparsers().choices)


def summaries() -> dict[str, str]:
    """Every command's one-line help, as `mm-lab --help` lists it."""
    return {a.dest: a.help or "" for a in _subparsers()._choices_actions}


def command_help(name: str, width: int = WIDTH) -> str:
    """`mm-lab NAME --help` as the parser prints it at `width` columns."""
    with _columns(width):
        return subcommands()[name].format_help()


def command_usage(name: str, width: int = WIDTH) -> str:
    """The usage lines of `mm-lab NAME` (every flag and choice), without the word 'usage:'."""
    with _columns(width + len("usage: ")):
        lines = subcommands()[name].format_usage().removeprefix("usage: ").splitlines()
    return "\n".join([lines[0], *(line[len("usage: ") :] for line in lines[1:])]) + "\n"


def reference_markdown(width: int = WIDTH) -> str:
    """One section per command: its description and its whole `--help` in a code block."""
    parts, helps = [], summaries()
    for name, parser in subcommands().items():
        with _columns(width):
            text = parser.format_help()
        parts.append(f"## mm-lab {name}\n\n{_sentence(helps.get(name, ''))}\n\n```text\n{text.rstrip()}\n```\n")
    return "\n".join(parts)


def _sentence(text: str) -> str:
    return f"{text[:1].upper()}{text[1:]}." if text else ""


def expand(markdown: str, width: int = WIDTH) -> str:
    """`markdown` with every mm-lab marker replaced by what the parsers print now."""

    def replace(match: re.Match[str]) -> str:
        if match.group(2):
            return f"```text\n{command_usage(match.group(2), width).rstrip()}\n```"
        return reference_markdown(width)

    return _MARKER.sub(replace, markdown)
