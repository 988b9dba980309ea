"""What the page needs beyond viser's widgets: a style sheet and one small script, as constant HTML.

viser 1.1.1 renders `gui.add_html` with innerHTML (so a `<style>` applies) and gives a text input
no id, so its `<label for=...>` names nothing and a screen reader cannot name the field (the
passcode, the value boxes of the log sliders). The script links such labels: it gives the input in
the label's row the id the label points at, again whenever viser re-renders the panel.

viser's panel sends every message through one 50 ms throttle that keeps only the latest message: a
value typed less than 50 ms after the previous message is held back, and an Enter pressed before it
leaves replaces it with the form's submit, so the server commits the old value and never hears the
new one. The script holds Enter in a form's text input back by 120 ms (past that throttle) and then
submits the form itself, so the value always goes out before its submit.

Everything here is the project's own constant text: nothing a browser sent goes into it.
"""

from __future__ import annotations

import html
from collections.abc import Sequence

#: Links every `<label for=X>` without an element X to the input in its row (viser's text inputs).
_LINK_LABELS = """
if (!window.mmLabLabels) {
  window.mmLabLabels = true;
  var due = false;
  var link = function () {
    due = false;
    document.querySelectorAll('label[for]').forEach(function (label) {
      if (document.getElementById(label.htmlFor)) return;
      var row = label.closest('.mantine-Flex-root');
      var input = row ? row.querySelector('input:not([type=hidden]), textarea') : null;
      if (input) input.id = label.htmlFor;
    });
  };
  new MutationObserver(function () {
    if (!due) { due = true; requestAnimationFrame(link); }
  }).observe(document.body, { childList: true, subtree: true });
  link();
  document.addEventListener('keydown', function (event) {
    var input = event.target;
    if (event.key !== 'Enter' || event.isComposing || !input || input.tagName !== 'INPUT') return;
    var form = input.form;
    if (!form || typeof form.requestSubmit !== 'function') return;
    event.preventDefault();
    event.stopPropagation();
    setTimeout(function () { if (form.isConnected) form.requestSubmit(); }, 120);
  }, true);
}
"""


#: viser pulls a chart's legend 1em up into the x axis label ("t [s]" over "m_c", its underscore lost).
#: A control's hint (Mantine's tooltip, 15rem wide, above the control) covered the control above it,
#: the one a user goes to next (the timeline's covered Play/Step/Reset): it is moved beside the
#: control panel, level with the control, over the 3D view, without its arrow. A modal sits at the
#: page's left (over the charts) under a light overlay, so the robot stays in view.
PAGE_CSS = (
    ".uplot .u-legend { margin-top: 0 !important; line-height: 1.5; }",
    ".mantine-Tooltip-tooltip { translate: calc(-50% - 17rem) calc(100% + 10px); }",
    ".mantine-Tooltip-arrow { display: none; }",
    # a modal (the ? key map) sat centred over the robot, under a dark overlay: the robot vanished
    ".mantine-Modal-inner { justify-content: flex-start !important; padding-left: 2rem !important; }",
    ".mantine-Modal-overlay { background: rgba(0, 0, 0, 0.15) !important; backdrop-filter: none !important; }",
)


def page_extras(css: Sequence[str] = ()) -> str:
    """HTML for `gui.add_html`: PAGE_CSS, the style rules `css` and the label-linking script (runs once per page)."""
    script = " ".join(line.strip() for line in _LINK_LABELS.strip().splitlines())
    css = (*PAGE_CSS, *css)
    # An image that fails to load runs its onerror: the one way to run a script from viser's HTML
    # (innerHTML does not run <script> elements). "data:," is empty: no request, no console error.
    return (
        f"<style>{' '.join(css)}</style>"
        f'<img src="data:," alt="" style="display:none" onerror="{html.escape(script, quote=True)}">'
    )
