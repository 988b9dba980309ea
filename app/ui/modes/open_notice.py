"""Open mode: a browser that joins a run already going is told it is shared, and where Reset is.

In open mode every browser drives the same simulation through the same panel, so a second visitor
who opens the page mid-run sees settings and a clock they did not choose, and their Reset restarts
everybody's run. The notice goes to the arriving browser only (viser's per-client notification).
A browser alone on the run is told only once its page has said it is not a reload of a tab this
server knows (the seat token of `app.ui.page.seat_token`), or after `HELLO_SECONDS` without a word.
"""

from __future__ import annotations

import viser

#: A browser is told when others are watching, or when the run has gone on this long [s] (someone drove it).
MID_RUN_SECONDS = 1.0
#: A lone browser's page has this long to report its seat token [s] before it is told anyway.
HELLO_SECONDS = 3.0
#: The notice closes itself after this long [s] (it has a close button too).
NOTICE_SECONDS = 20.0

#: What a browser alone on a run going on is told: open mode cannot tell a reload from a newcomer.
LONE = "This simulation was already running when this page opened (yours, if you reloaded; or someone else's)"
WHERE_RESET = "Reset (Run tab, top of the panel on the right, or the r key) restarts it at t = 0 for everyone."


def shared_run_notice(others: int, t: float) -> tuple[str, str] | None:
    """(title, body) for a browser joining an open-mode run with `others` browsers on it at time t [s], or None."""
    if others <= 0 and t < MID_RUN_SECONDS:
        return None
    who = (
        f"{others} other browser{'s are' if others > 1 else ' is'} on this simulation"
        if others > 0
        else LONE  # a lone browser may be the one that started it, back after a reload
    )
    body = f"{who} (it had run {t:.1f} s when you joined): everyone here drives it and sees every change. {WHERE_RESET}"
    return "This run is shared", body


def tell_joiner(client: viser.ClientHandle, others: int, t: float) -> bool:
    """Show the arriving browser the shared-run notice if it joins mid-run; True when one was shown."""
    notice = shared_run_notice(others, t)
    if notice is None:
        return False
    client.add_notification(
        notice[0], notice[1], with_close_button=True, auto_close_seconds=NOTICE_SECONDS, color="blue"
    )
    return True
