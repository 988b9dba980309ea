"""The page's own script: keyboard shortcuts and the page's URL reach the server through one text widget.

viser's client has no keyboard API and strips the URL's query from its websocket address, so the
panel carries a small script of the server's own (an <img onerror> in an HTML widget: React does
not run <script> tags). It finds a marker text input, hides its row, writes the page's
address into it once (its base makes *Copy link*'s link, its query a link `app.ui.panel.links`
validates), then one token per key press, and a copy script's result (`app.ui.panel.link_panel`).
Before the address it reports the seat token the server gave this tab (kept in the tab's
sessionStorage, or none): lab mode gives a reloaded page its own run back by it (`app.ui.page.seat_token`).
Everything it sends is a token from a fixed set or an address; nothing from the page is ever
executed or used as a path, and a key goes through the same lock as a click (a locked viewer's
keys do nothing).
"""

from __future__ import annotations

import html
import re
import threading
from collections.abc import Callable
from typing import Any

import viser

from app.ui.widgets import set_value

#: Keys the script forwards, as tokens: never while the focus is in a text field or on a slider or dropdown.
KEYS: dict[str, str] = {
    " ": "space",
    "ArrowRight": "right",
    "ArrowLeft": "left",
    "r": "r",
    "f": "f",
    "p": "p",
    "?": "help",
    "Escape": "escape",
}
#: What each token does, for the help overlay.
KEY_HELP: tuple[tuple[str, str], ...] = (
    ("space", "play / pause"),
    ("→", "step 0.1 s (paused: one log step along the timeline)"),
    ("←", "paused: one log step back along the timeline"),
    ("r", "reset to t = 0"),
    ("f", "follow the robot on / off"),
    ("p", "presentation mode on / off"),
    ("?", "this help"),
)
_MARKER = "__mm_page__"
#: A page size: two integers of at most 5 digits.
_SIZE = re.compile(r"[0-9]{1,5}x[0-9]{1,5}")
#: Longest message the channel reads [characters].
MAX_MESSAGE = 2500
#: The script cuts a longer page address to this [characters] (its query is then refused as too long).
MAX_URL = 2400
#: What the copy script reports: on the clipboard, or not allowed (the link is left selected).
COPY_TOKENS = ("ok", "no")
#: A seat token as the page reports it: none, or what `secrets.token_urlsafe` makes (app.ui.page.seat_token).
_SEAT = re.compile(r"[A-Za-z0-9_-]{16,64}")
#: The tab's sessionStorage key that holds its seat token.
SEAT_KEY = "mm-lab-seat"

_SCRIPT = r"""
(function () {
  var marker = "%(marker)s", keys = %(keys)s, n = 0, input = null, MAX_URL = %(max_url)d;
  var seat = "";  // the seat token this tab was given before it (re)loaded, read once, before any new one
  try { seat = window.sessionStorage.getItem("%(seat_key)s") || ""; } catch (e) { seat = ""; }
  function find() {
    if (input && document.contains(input)) return input;
    var all = document.querySelectorAll("input");
    for (var i = 0; i < all.length; i++) if (all[i].value === marker) { input = all[i]; break; }
    if (input) {
      // Hide the widget's whole row: up from the input to the element that holds its label too.
      var row = input.closest(".mantine-TextInput-root");
      for (var up = 0; up < 4 && row && !row.querySelector("label"); up++) row = row.parentElement;
      if (row && row.querySelector("label") && row.parentElement) row.parentElement.style.display = "none";
      input.setAttribute("aria-hidden", "true"); input.tabIndex = -1;
    }
    return input;
  }
  function send(text) {
    var el = find(); if (!el) return false;
    var set = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, "value").set;
    set.call(el, text + "|" + (++n));
    el.dispatchEvent(new Event("input", { bubbles: true }));
    el.dispatchEvent(new Event("change", { bubbles: true }));
    return true;
  }
  function hello(tries) {
    // a slow page: up to 60 s
    if (!find()) { if (tries > 0) setTimeout(function () { hello(tries - 1); }, 250); return; }
    // the seat first: it may bring a run back, which the address's link must not change again
    queue.push("seat:" + seat, "url:" + window.location.href.slice(0, MAX_URL));
    if (!pumping) pump();
    setTimeout(reportSize, 3 * GAP);
  }
  // The page's size in CSS pixels (viser reports only the 3D canvas, in device pixels): presentation
  // mode sizes its charts to it.
  var sized = null;
  function reportSize() { queue.push("size:" + window.innerWidth + "x" + window.innerHeight); if (!pumping) pump(); }
  // viser sends a panel's widget updates at most once per 50 ms and drops all but the latest in
  // between: keys pressed faster are queued and sent GAP ms apart, so none is lost.
  var queue = [], pumping = false, GAP = 70;
  function pump() {
    if (!queue.length) { pumping = false; return; }
    pumping = true;
    if (send(queue[0])) queue.shift();
    setTimeout(pump, GAP);
  }
  // viser sizes a chart to its box when the box resizes; a box resized while its panel was hidden or
  // sliding (presentation mode on a busy machine) can leave the chart at a stale width: a 1 px nudge
  // of the box makes it measure again.
  function unnudge(box) { box.style.paddingRight = ""; delete box.dataset.mmNudged; }
  function fitCharts() {
    var boxes = document.querySelectorAll(".uplot-container");
    for (var i = 0; i < boxes.length; i++) {
      var box = boxes[i], plot = box.querySelector(".uplot");
      if (!plot || !box.clientWidth || box.dataset.mmNudged) continue;
      if (Math.abs(box.clientWidth - plot.getBoundingClientRect().width) <= 8) continue;
      box.dataset.mmNudged = "1"; box.style.paddingRight = "1px";
      setTimeout(unnudge.bind(null, box), 150);
    }
  }
  if (window.__mmPage) return; window.__mmPage = true;
  // A panel rebuilt (presentation mode, the Class tab) brings a new marker box: hide its row too.
  setInterval(function () { if (input && !document.contains(input)) input = null; find(); fitCharts(); }, 700);
  window.__mmSend = function (text) { queue.push(text); if (!pumping) pump(); };  // the copy script's report
  hello(240);
  window.addEventListener("resize", function () { clearTimeout(sized); sized = setTimeout(reportSize, 300); });
  document.addEventListener("keydown", function (ev) {
    var t = ev.target, tag = t && t.tagName, role = t && t.getAttribute && t.getAttribute("role");
    if (tag === "INPUT" || tag === "TEXTAREA" || tag === "SELECT" || (t && t.isContentEditable)) return;
    if (role === "slider" || role === "combobox" || role === "textbox") return;  // the widget's own keys
    if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
    var token = keys[ev.key]; if (!token || !find()) return;
    if (queue.length < 16) queue.push("key:" + token);
    if (!pumping) pump();
    ev.preventDefault();
  }, true);
})();
"""


def script_html() -> str:
    """The HTML widget that runs the page script (attribute-escaped)."""
    import json

    js = _SCRIPT % {"marker": _MARKER, "keys": json.dumps(KEYS), "max_url": MAX_URL, "seat_key": SEAT_KEY}
    return f'<img src="data:," alt="" style="display:none" onerror="{html.escape(js, quote=True)}">'


def parse_message(text: str) -> tuple[str, str] | None:
    """('key', token), ('url', address), ('copy', token), ('size', 'WxH') or ('seat', token or '') from what
    the script wrote, else None."""
    if not isinstance(text, str) or len(text) > MAX_MESSAGE or text == _MARKER:
        return None
    body, sep, counter = text.rpartition("|")
    if not sep or not counter.isdigit():
        return None
    kind, _, value = body.partition(":")
    if kind == "key" and value in KEYS.values():
        return ("key", value)
    if kind == "url":
        return ("url", value)
    if kind == "size" and _SIZE.fullmatch(value):
        return ("size", value)
    if kind == "copy" and value in COPY_TOKENS:
        return ("copy", value)
    if kind == "seat" and (value == "" or _SEAT.fullmatch(value)):
        return ("seat", value)
    return None


def parse_size(value: str) -> tuple[int, int]:
    """(width, height) [CSS px] from a size message's 'WxH'."""
    w, h = value.split("x")
    return int(w), int(h)


def _ignore(_value: str, _client: Any) -> None:
    """A message nobody listens to."""


class PageChannel:
    """The marker widget and the script in one GUI scope; calls back per key press, page address and copy."""

    def __init__(
        self,
        gui: viser.GuiApi,
        on_key: Callable[[str, Any], None],
        on_url: Callable[[str, Any], None],
        on_copy: Callable[[str, Any], None] | None = None,
        on_size: Callable[[int, int, Any], None] | None = None,
        on_seat: Callable[[str, Any], None] | None = None,
    ) -> None:
        self._lock = threading.Lock()
        self.box = gui.add_text("page", _MARKER)
        self.script = gui.add_html(script_html())
        self._calls = {"key": on_key, "url": on_url, "copy": on_copy or _ignore, "seat": on_seat or _ignore}
        self._on_size = on_size
        self.box.on_update(self._received)

    def _received(self, event: Any) -> None:
        message = parse_message(self.box.value)
        if message is None:
            return
        kind, value = message
        client = getattr(event, "client", None)
        with self._lock:  # one key at a time, in order
            set_value(self.box, _MARKER)  # so the script finds the box again if the panel re-renders it
            if kind == "size":
                if self._on_size is not None:
                    self._on_size(*parse_size(value), client)
            else:
                self._calls[kind](value, client)

    def remove(self) -> None:
        """Take the widgets out of the page."""
        self.box.remove()
        self.script.remove()
