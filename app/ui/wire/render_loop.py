"""The render loop: one thread that renders every live session in turn at the scene rate.

It only reads (snapshots, recorder windows) and pushes to the browsers; it renders only while a
browser is connected. One broken session must not stop the others: its error is counted and
printed (the first few), and a session that fails RENDER_FAILURES times in a row is no longer
rendered (its views are gone, e.g. the tab closed mid-frame).
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable, Sequence

from app.ui.session import Session
from app.ui.wire.shared_frames import RoundBuffers, one_wake

#: A session whose render fails this many times in a row is no longer rendered.
RENDER_FAILURES = 10
#: Tracebacks printed at most (the count goes on in `errors`).
PRINTED_ERRORS = 5
#: A nudged round starts at least this fraction of a period after the last one began: a drag's
#: moves at the pointer's rate cost at most twice the scene rate, never a round per move.
NUDGE_GAP = 0.5


class RenderLoop:
    """Calls `Session.render` of every session `rate` times a second while `watched()`.

    Args:
        sessions: the live sessions now (asked every round).
        watched: whether any browser is connected.
        rate: rounds per second [Hz].
        buffers: the message buffers a round writes to (the server's, every browser's); what it
            queues is sent after one wake of viser's event loop (`shared_frames.one_wake`), not one
            per message.
    """

    def __init__(
        self,
        sessions: Callable[[], Sequence[Session]],
        watched: Callable[[], bool],
        rate: float,
        buffers: Callable[[], RoundBuffers] = RoundBuffers,
    ) -> None:
        self._sessions = sessions
        self._watched = watched
        self._buffers = buffers
        self.period = 1.0 / rate
        self.errors = 0  #: renders that raised, since the start
        self.nudged = 0  #: rounds started early by a nudge, since the start
        self._halt = threading.Event()
        self._nudged = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Start the thread."""
        self._thread = threading.Thread(target=self._run, name="mm-lab-render", daemon=True)
        self._thread.start()

    def nudge(self) -> None:
        """Start the next round now, not at the next tick (a driver's pull is in a snapshot): the
        teacher sees the spring in the frame after the pull, whatever the phase of the rounds."""
        self._nudged.set()

    def stop(self, timeout: float = 2.0) -> None:
        """End the thread (waits at most `timeout` seconds for the round in progress)."""
        self._halt.set()
        self._nudged.set()
        if self._thread is not None:
            self._thread.join(timeout)

    def _run(self) -> None:
        while not self._halt.is_set():
            start = time.perf_counter()
            try:
                if self._watched():
                    with one_wake(self._buffers()):
                        self.round(start)
            except Exception:
                self._count_error()
            self._pause(start)

    def _pause(self, start: float) -> None:
        """Until a period after `start`, or a nudge (but not before NUDGE_GAP of a period after it)."""
        left = self.period - (time.perf_counter() - start)
        if left > 0 and self._nudged.wait(left) and not self._halt.is_set():
            self._halt.wait(max(0.0, NUDGE_GAP * self.period - (time.perf_counter() - start)))
            self.nudged += 1
        self._nudged.clear()

    def round(self, now: float) -> None:
        """Render every session once (a function of its own: no local outlives the round and keeps
        a departed browser's session alive)."""
        for session in self._sessions():
            if self._halt.is_set():
                break
            try:
                session.render(now)
                session.render_failures = 0
            except Exception:  # one broken session must not stop the others
                self._count_error()
                session.render_failures += 1
                if session.render_failures >= RENDER_FAILURES:
                    session.closed = True

    def _count_error(self) -> None:
        self.errors += 1
        if self.errors <= PRINTED_ERRORS:
            traceback.print_exc()
