"""The class view's one thread: samples every seat and refreshes every teacher's Class tab (app.ui.modes.class_view)."""

from __future__ import annotations

import threading
import time
import traceback

from app.ui.modes.class_roll import SAMPLE_HZ, ClassRoll
from app.ui.modes.class_view import REFRESH_EVERY, ClassView


class ClassWatch:
    """One thread: samples every seat SAMPLE_HZ times a second and refreshes every teacher's Class tab."""

    def __init__(self, roll: ClassRoll) -> None:
        self.roll = roll
        self.views: list[ClassView] = []
        self.errors = 0
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mm-lab-class", daemon=True)

    def start(self) -> None:
        """Start sampling."""
        self._thread.start()

    def add(self, view: ClassView) -> None:
        """Refresh this teacher's tab from now on."""
        self.views = [*self.views, view]

    def remove(self, view: ClassView) -> None:
        """Stop refreshing it."""
        view.close()
        self.views = [v for v in self.views if v is not view]

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the thread."""
        self._halt.set()
        if self._thread.is_alive():
            self._thread.join(timeout)

    def _run(self) -> None:
        k = 0
        period = 1.0 / SAMPLE_HZ
        while not self._halt.is_set():
            start = time.monotonic()
            try:
                self.roll.sample(start)
                k += 1
                if k % REFRESH_EVERY == 0:
                    for view in self.views:
                        self._refresh(view, start)
            except Exception:  # the class view must survive any seat
                self._failed()
            self._halt.wait(max(0.0, period - (time.monotonic() - start)))

    def _refresh(self, view: ClassView, now: float) -> None:
        """One teacher's tab (a failure there leaves the other teachers' tabs refreshed)."""
        try:
            view.refresh(now)
        except Exception:
            self._failed()

    def _failed(self) -> None:
        self.errors += 1
        if self.errors <= 3:
            traceback.print_exc()
