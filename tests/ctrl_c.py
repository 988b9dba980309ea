"""Child processes that a Ctrl-C reaches, whatever started the test run."""

from __future__ import annotations

import signal


def ctrl_c_default() -> None:
    """A `preexec_fn`: SIGINT back to its default in the child.

    A shell starts a background job (`bash .ci/run &`, nohup) with SIGINT ignored and its children
    inherit that; Python then never installs its KeyboardInterrupt handler, and a test's Ctrl-C does
    nothing (seen: the serve and sweep Ctrl-C tests red only when CI was started in the background).
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)
