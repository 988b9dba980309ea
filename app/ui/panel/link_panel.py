"""The Run tab's *Copy link* and what a page's link does to the run its seat drives (class UX, B4).

A page reports its address once it loads (`app.ui.page.page_script`); `LinkDesk.page_reported` checks
the query (`app.ui.panel.links.plan_link`) and applies it as the same changes made by hand would be:
the lesson chosen in the Lessons tab, then `Commands.change` of the settings that differ. A link
without a lesson closes the one loaded (its settings then start at t = 0). A locked
seat (a presenter-mode viewer) does not apply it and says so; the seat applies it when its page is
unlocked as the teacher's, once per page load. *Copy link* writes the link of the current scenario
into a text field (always there to select by hand) and the small script below copies it to the
clipboard when the browser allows (navigator.clipboard needs a secure context: https or localhost;
otherwise the older execCommand copy of the selected field, or the user's Ctrl+C). The link's base is
the address the page reported, never a guess from the Host header.
"""

from __future__ import annotations

import html
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import viser

from app.ui.lessons.lessons_view import LessonsView
from app.ui.panel.links import differences, link_query, page_address, plan_link
from app.ui.run.commands import Commands
from app.ui.widgets import set_value

#: The link field's label; the copy script finds the field by it.
LINK_LABEL = "link to share"
COPY_BUTTON = "Copy link"
#: Page addresses remembered per seat (open mode's one seat serves every browser).
MAX_PAGES = 256
HELD_NOTICE = (
    "link not applied: in presenter mode everyone watches the teacher's simulation, and only the "
    "teacher's page applies a link (when it is unlocked)"
)
COPIED = "link copied to the clipboard"
NOT_COPIED = (
    "this browser does not let the page use the clipboard here (it needs https or localhost): the link "
    "is selected in the field under Copy link, press Ctrl+C"
)

_SCRIPT = r"""
(function () {
  if (window.__mmLink) return; window.__mmLink = true;
  var LABEL = %(label)s, BUTTON = %(button)s;
  function field() {
    var labels = document.querySelectorAll("label");
    for (var i = 0; i < labels.length; i++) {
      if (labels[i].textContent.trim() !== LABEL) continue;
      for (var row = labels[i], up = 0; up < 5 && row; up++, row = row.parentElement) {
        var input = row.querySelector("input"); if (input) return input;
      }
    }
    return null;
  }
  function report(ok) { if (window.__mmSend) window.__mmSend("copy:" + (ok ? "ok" : "no")); }
  function legacy() { try { return document.execCommand("copy"); } catch (e) { return false; } }
  function copy(input) {
    input.focus(); input.select();  // selected either way: ready for Ctrl+C
    if (navigator.clipboard && window.isSecureContext) {
      navigator.clipboard.writeText(input.value).then(function () { report(true); }, function () { report(legacy()); });
    } else report(legacy());
  }
  // The server writes the link into the field after the click; wait for it (an unchanged link is not resent).
  document.addEventListener("click", function (ev) {
    var b = ev.target && ev.target.closest ? ev.target.closest("button") : null;
    if (!b || b.textContent.trim() !== BUTTON) return;
    var first = field(), old = first ? first.value : null, t0 = Date.now();
    (function wait() {
      var el = field(), waited = Date.now() - t0;
      if (el && el.value && (el.value !== old || waited > 1500)) { copy(el); return; }
      if (waited < 4000) setTimeout(wait, 50);
    })();
  }, true);
})();
"""


def copy_script_html() -> str:
    """The HTML widget that runs the copy script (attribute-escaped, no <script>: React would not run it)."""
    import json

    js = _SCRIPT % {"label": json.dumps(LINK_LABEL), "button": json.dumps(COPY_BUTTON)}
    return f'<img src="data:," alt="" style="display:none" onerror="{html.escape(js, quote=True)}">'


class LinkDesk:
    """*Copy link*, the link field, and a page's link applied to `commands` through its seat's lessons view."""

    def __init__(
        self,
        gui: viser.GuiApi,
        commands: Commands,
        lessons: LessonsView,
        notify: Callable[[str, bool], None],
        after: Callable[[], None],
    ) -> None:
        self.commands, self.lessons, self._notify, self._after = commands, lessons, notify, after
        self.button = gui.add_button(
            COPY_BUTTON,
            icon=viser.Icon.LINK,
            hint="The address of this lesson and these settings (shown below); opening it sets them again",
        )
        self.field = gui.add_text(LINK_LABEL, "")  # no hint: its tooltip would cover the button while selected
        self.script = gui.add_html(copy_script_html())
        self._shown = ""
        self._bases: OrderedDict[int, str] = OrderedDict()  #: client id -> the address its page reported
        self.held: str | None = None  #: a locked page's query, applied if it is unlocked
        #: Maps the address a page reported to the one its links should carry (a lab on several
        #: processes: the one URL, not this process's own port; app.ui.hall), or None: the same
        self.rebase: Callable[[str], str] | None = None
        self.button.on_click(commands.guard(self._copy))
        self.field.on_update(self._edited)

    # -- a page's link -------------------------------------------------------------------------
    def page_reported(self, href: str, client: Any, locked: bool) -> None:
        """A page loaded at `href`: remember its base; apply its query (a locked seat holds it and says so)."""
        base, query = page_address(href)
        cid = getattr(client, "client_id", -1)
        if base is not None:
            if self.rebase is not None:
                base = self.rebase(base)
            self._bases[cid] = base
            self._bases.move_to_end(cid)
            while len(self._bases) > MAX_PAGES:
                self._bases.popitem(last=False)
        if not query.lstrip("?"):
            return
        if locked:
            self.held = query
            self._notify(HELD_NOTICE, True)
            return
        self.commands.guard(self.apply)(query)

    def unlocked(self) -> None:
        """The seat was unlocked (the teacher): its page's link applies now, once."""
        query, self.held = self.held, None
        if query is not None:
            self.commands.guard(self.apply)(query)

    def apply(self, query: str) -> None:
        """Open the link: its lesson as if chosen in the Lessons tab, then its settings as if set by hand."""
        c = self.commands
        plan = plan_link(query, self.lessons.lessons, c.start, c.choices)
        if plan is None:
            return
        closed = c.lesson if plan.lesson is None else None
        if plan.lesson is not None:
            self.lessons.choose(plan.lesson.slug)
        if closed is not None:  # a link without a lesson opens none: its settings from t = 0, the lesson closed
            c.load(plan.target, None)
        else:
            changes = differences(c.scenario, plan.target)
            if changes:
                c.change(**changes)
        self._after()
        self._notify(plan.notice(closed.number if closed is not None else None), bool(plan.ignored))

    # -- Copy link ----------------------------------------------------------------------------
    def link(self, client: Any) -> str:
        """The link of the current lesson and settings, on the address `client`'s page reported."""
        c = self.commands
        lesson = c.lesson
        base_scenario = lesson.scenario if lesson is not None else c.start
        query = link_query(
            c.scenario, str(lesson.number) if lesson is not None else None, base=base_scenario, choices=c.choices
        )
        base = self._bases.get(getattr(client, "client_id", -1))
        return (base or "") + query if base or query else ""

    def _copy(self, event: Any) -> None:
        text = self.link(getattr(event, "client", None))
        if not text:
            text = "(this page did not report its address: copy the address bar)"
        self._shown = text
        set_value(self.field, text)

    def _edited(self, event: Any) -> None:
        """The field shows the server's link only (a browser's edit is put back; nothing in it is read)."""
        if getattr(event, "client", None) is not None and self.field.value != self._shown:
            set_value(self.field, self._shown)

    def copied(self, token: str, _client: Any) -> None:
        """The copy script's report: 'ok' (on the clipboard) or 'no' (select it by hand)."""
        self._notify(COPIED if token == "ok" else NOT_COPIED, token != "ok")
