"""The parts of a running AppServer that tests read: the mode's session and panels (no facade on the server)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from app.ui.modes import LabMode, OpenMode, PresenterMode, SharedMode
from app.ui.panel.seat import Seat
from app.ui.server import AppServer
from app.ui.session import Session


def shared(app: AppServer) -> Session:
    """The one session of open and presenter modes."""
    mode = app.mode
    assert isinstance(mode, SharedMode), f"{mode.name} mode has no shared session"
    return mode.session


def panel(app: AppServer) -> Seat:
    """Open mode's one panel, shared by every browser."""
    mode = app.mode
    assert isinstance(mode, OpenMode), f"only open mode has one shared panel, not {mode.name}"
    return mode.seat


def presenter(app: AppServer) -> PresenterMode:
    """The server's presenter mode."""
    assert isinstance(app.mode, PresenterMode)
    return app.mode


def lab_mode(app: AppServer) -> LabMode:
    """The server's lab mode."""
    assert isinstance(app.mode, LabMode)
    return app.mode


def capture(session: Session, monkeypatch: Any) -> dict[str, Any]:
    """What the render hands the scene and the charts: seen["snap"], seen["rows"], seen["twin_rows"]."""
    seen: dict[str, Any] = {}
    update_robot, update_plots = session.scene.update_robot, session.plots.update

    def robot(snap: Any, follow: bool = True) -> None:
        seen["snap"] = snap
        update_robot(snap, follow)

    def plots(rows: np.ndarray, psi: np.ndarray, twin_rows: np.ndarray | None = None) -> None:
        seen["rows"], seen["twin_rows"] = rows, twin_rows
        update_plots(rows, psi, twin_rows)

    monkeypatch.setattr(session.scene, "update_robot", robot)
    monkeypatch.setattr(session.plots, "update", plots)
    return seen


def far_rows(room: Any, timeout: float = 30.0) -> list[Any]:
    """The class rows of another lab process (app.ui.hall.room.RemoteRoom), asked until it answers:
    on a loaded machine one answer may miss the class view's short limit (the class view skips that
    refresh and leaves the process alone a while; a test waits and asks again at once)."""
    from app.ui.hall.peers import PeerError

    deadline = time.monotonic() + timeout
    while True:
        try:
            return list(room.summary(time.monotonic())[0])
        except PeerError:
            if time.monotonic() > deadline:
                raise
            room._silent_until = 0.0
            time.sleep(0.2)
