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
from collections.abc import Callable, Iterable, Sequence

import viser

from app.ui.session import Session
from app.ui.wire.shared_frames import one_wake

#: A session whose render fails this many times in a row is no longer rendered.
RENDER_FAILURES = 10
#: Tracebacks printed at most (the count goes on in `errors`).
PRINTED_ERRORS = 5


class RenderLoop:
    """Calls `Session.render` of every session `rate` times a second while `watched()`.

    Args:
        sessions: the live sessions now (asked every round).
        watched: whether any browser is connected.
        rate: rounds per second [Hz].
        clients: the browsers connected now; what a round queues for them is sent after one wake of
            viser's event loop (`shared_frames.one_wake`), not one per message.
    """

    def __init__(
        self,
        sessions: Callable[[], Sequence[Session]],
        watched: Callable[[], bool],
        rate: float,
        clients: Callable[[], Iterable[viser.ClientHandle]] = tuple,
    ) -> None:
        self._sessions = sessions
        self._watched = watched
        self._clients = clients
        self.period = 1.0 / rate
        self.errors = 0  #: renders that raised, since the start
        self._halt = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Start the thread."""
        self._thread = threading.Thread(target=self._run, name="mm-lab-render", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """End the thread (waits at most `timeout` seconds for the round in progress)."""
        self._halt.set()
        if self._thread is not None:
            self._thread.join(timeout)

    def _run(self) -> None:
        while not self._halt.is_set():
            start = time.perf_counter()
            try:
                if self._watched():
                    with one_wake(self._clients()):
                        self.round(start)
            except Exception:
                self._count_error()
            self._halt.wait(max(0.0, self.period - (time.perf_counter() - start)))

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
