"""Live reload of controller files: a light thread re-loads a saved file, each session restarts on it.

`FileWatcher` (one thread per server) checks the modification time and size of every controller
file the command line named, twice a second, and re-loads a file that changed (`ControllerFile.
refresh`: executed once, whatever the number of sessions). `ReloadFollower` (one per session,
polled by the render loop: a version comparison, nothing slow) sees the new version and, if the
session runs that file (as its controller or as the twin), restarts it at t = 0 with a notice. A
version that does not load stops the run with the file, the line and the error (the old version
never keeps running); the next save that loads restarts it.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Sequence

from app.sim.controller_files import ControllerFile
from app.ui.run.commands import Commands

#: How often the files are checked [s] (a save shows within about twice this).
POLL_SECONDS = 0.5


class FileWatcher:
    """A daemon thread that re-loads the controller files when they change on disk."""

    def __init__(self, files: Sequence[ControllerFile], period: float = POLL_SECONDS) -> None:
        self.files = tuple(files)
        self.period = period
        self._halt = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> FileWatcher:
        """Start the thread (nothing to do without files)."""
        if self.files and self._thread is None:
            self._thread = threading.Thread(target=self._run, name="mm-lab-file-watch", daemon=True)
            self._thread.start()
        return self

    def stop(self, timeout: float = 1.0) -> None:
        """End the thread."""
        self._halt.set()
        if self._thread is not None:
            self._thread.join(timeout)

    def check(self) -> None:
        """Re-load every file that changed since its last load."""
        for file in self.files:
            try:
                file.refresh()
            except Exception:  # the watcher must survive anything a file does on import
                traceback.print_exc()

    def _run(self) -> None:
        while not self._halt.wait(self.period):
            self.check()


class ReloadFollower:
    """Restarts one session's run at t = 0 when a file it runs was re-loaded."""

    def __init__(self, commands: Commands, period: float = POLL_SECONDS / 2) -> None:
        self.commands = commands
        self.period = period
        self._seen = commands.choices.version()
        self._due = 0.0

    def poll(self, now: float | None = None) -> None:
        """Compare the files' versions with the last seen; restart the run on a new one it uses."""
        now = time.perf_counter() if now is None else now
        if now < self._due:
            return
        self._due = now + self.period
        choices = self.commands.choices
        version = choices.version()
        if version == self._seen:
            return
        changed = [f for f, a, b in zip(choices.files, version, self._seen, strict=True) if a != b]
        self._seen = version
        in_use = (self.commands.scenario.controller, self.commands.compare)
        used = [f for f in changed if str(f.path) in in_use]
        if used:
            self.commands.restart_reloaded(used)
        else:
            self.commands.touch()  # the dropdowns show the file's name, which may have changed
