"""Text from outside mm-lab's source, as markdown that shows exactly that text (classroom rule 3).

viser renders `gui.add_markdown` as GitHub-flavoured markdown with raw HTML, unsanitised: a CSV's
status `![x](https://host/p)` would make every browser fetch that image, `[a](...)` would be a link,
`*` emphasis, a backtick a code span. `literal` is the one way such a string (a CSV's comment lines,
a controller file's `name`, a link's values, a file name) reaches a markdown or HTML widget:

- `& < > " '` become character references (no tag, no entity of the text's own);
- every other ASCII punctuation character is backslash-escaped (no emphasis, link, image, code
  span, heading, list, table, footnote or line break);
- whitespace runs, newlines included, become one space (the text stays one line: no new block);
  control and bidi-override characters become U+FFFD (nothing hidden, nothing reordered);
- an empty `<wbr>` (no text, no request) goes after each `:` and `@` and between `www` and `.`:
  GitHub's autolinks (`https://x`, `www.x`, `a@b.c`) are found in the *unescaped* text, so
  backslashes alone do not stop them.

Not for inside backticks (a code span shows backslashes as they are): wrap in `literal_code` instead.
"""

from __future__ import annotations

import re

__all__ = ["literal", "literal_code"]

#: HTML's special characters, as character references (markdown decodes them back to the character).
_REFERENCES = {"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;"}
#: CommonMark lets a backslash escape any ASCII punctuation character; these are the rest of them.
_PUNCTUATION = frozenset("!#$%()*+,-./:;=?@[\\]^_`{|}~") - set(_REFERENCES)
#: Characters shown as U+FFFD: C0/C1 controls (whitespace aside) and the bidi overrides and isolates.
_HIDDEN = re.compile("[\x00-\x08\x0e-\x1b\x7f-\x84\x86-\x9f\u202a-\u202e\u2066-\u2069]")
#: Where an autolink could start: after a scheme's or an address's separator, and in `www.`.
_BREAK_AFTER = frozenset(":@")
_WWW = re.compile(r"(?i)(?<=www)(?=\.)")
_WBR = "<wbr>"


def literal(text: str) -> str:
    """Markdown that renders as `text` itself: no markup, tag, link, image or autolink, on one line."""
    text = " ".join(_HIDDEN.sub("\ufffd", str(text)).split())
    parts = _WWW.split(text)
    return _WBR.join("".join(map(_escaped, part)) for part in parts)


def literal_code(text: str) -> str:
    """`text` in monospace, as literally as `literal` (an HTML code element: markdown's backticks can be closed)."""
    return f"<code>{literal(text)}</code>"


def _escaped(char: str) -> str:
    """One character as markdown that shows it."""
    if char in _REFERENCES:
        return _REFERENCES[char]
    if char in _PUNCTUATION:
        return "\\" + char + (_WBR if char in _BREAK_AFTER else "")
    return char
