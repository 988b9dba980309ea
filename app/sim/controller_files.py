"""The controller files the command line named: trusted, probed by a supervised worker, re-loaded on save.

Security: a file runs only when the command line names it (`trust`); `trusted` refuses any other
path, so a path arriving in a CSV, a JSON or a websocket message is never run. `offer` lists the
files `mm-lab serve --controller a.py --controller b.py` named in the live app's dropdowns. Even a trusted file
is executed only in a worker process (`app.sim.supervisor`): here the server keeps what a load
found (`ControllerInfo`: its name, n_states) or why it did not load.
"""

from __future__ import annotations

import threading
from pathlib import Path

from app.control.student import ControllerError, ControllerFileError, ControllerInfo
from app.errors import ConfigError
from app.sim.supervisor import Supervision, Worker


def probe(path: Path, supervision: Supervision | None = None) -> ControllerInfo:
    """Load the file in a worker of its own and return what it defines; ControllerFileError if it does not load."""
    worker = Worker(supervision)
    worker.path = path
    try:
        info, _ = worker.request(("probe", str(path)))
    except ControllerFileError:
        raise
    except ControllerError as exc:  # stuck, out of memory or dead while loading: it does not load
        raise ControllerFileError(str(exc)) from None
    finally:
        worker.close()
    assert isinstance(info, ControllerInfo)
    return info


class ControllerFile:
    """A controller file that can be re-loaded (the live app re-loads it on save); thread-safe.

    `current` is the last good load, or None while the file does not load; `error` says why;
    `version` counts the load attempts, so a simulation can tell that the file changed.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.current: ControllerInfo | None = None
        self.error: ControllerFileError | None = None
        self.mtime: float | None = None
        self.version = 0  #: +1 at every load attempt
        self._signature: tuple[int, int] | None = None  #: (mtime_ns, size) when last loaded
        self._lock = threading.Lock()
        self._name = self.path.stem
        self.reload()

    @property
    def name(self) -> str:
        """The controller's `name`: of the current load, else of the last good one, else the file's stem."""
        return self._name

    def _stat(self) -> tuple[int, int] | None:
        try:
            st = self.path.stat()
        except OSError:
            return None
        return st.st_mtime_ns, st.st_size

    def changed(self) -> bool:
        """Whether the file's modification time (or size) differs from the last load attempt."""
        return self._stat() != self._signature

    def refresh(self) -> bool:
        """Reload the file if it changed since the last attempt; returns whether it did."""
        with self._lock:
            if self._stat() == self._signature:
                return False
        self.reload()
        return True

    def reload(self) -> ControllerFileError | None:
        """Load the file again (in a worker); returns the error (also kept in `error`), None when it loaded."""
        with self._lock:
            self._signature = self._stat()
            self.mtime = None if self._signature is None else self._signature[0] / 1e9
            try:
                self.current, self.error = probe(self.path), None
                self._name = self.current.name
            except ControllerFileError as exc:
                self.current, self.error = None, exc
            self.version += 1
            return self.error

    def loaded(self) -> ControllerInfo:
        """The current load, or the load error."""
        with self._lock:
            current, error = self.current, self.error
        if current is None:
            raise error or ControllerFileError(f"{self.path}: not loaded")
        return current


_TRUSTED: dict[Path, ControllerFile] = {}


def trust(path: str | Path) -> ControllerFile:
    """Load a file the user named on the command line and allow simulations to run it."""
    key = Path(path).resolve()
    if key not in _TRUSTED:
        _TRUSTED[key] = ControllerFile(path)
    else:
        _TRUSTED[key].refresh()
    return _TRUSTED[key]


def trusted(path: str | Path) -> ControllerFile:
    """The file `trust` loaded, or a ConfigError: paths from anywhere else are never executed."""
    found = _TRUSTED.get(Path(path).resolve())
    if found is None:
        raise ConfigError(
            f"controller file {path} was not named on the command line: mm-lab runs a controller file only "
            f"when you name it with --controller {path}"
        )
    return found


_OFFERED: list[Path] = []


def offer(paths: list[str | Path]) -> list[ControllerFile]:
    """Trust these files and offer them (only them, in this order) in the live app's dropdowns."""
    files = [trust(p) for p in paths]
    _OFFERED[:] = [f.path.resolve() for f in files]
    return files


def offered() -> list[ControllerFile]:
    """The files `offer` named last."""
    return [_TRUSTED[p] for p in _OFFERED]


def trusted_paths() -> list[Path]:
    """Every file `trust` loaded (what another process of the same server may run: app.ui.hall)."""
    return list(_TRUSTED)


def offered_paths() -> list[Path]:
    """The files the dropdowns offer, in order."""
    return list(_OFFERED)
