"""The follow camera: each browser's camera rides along with the robot, keeping the user's view.

Following moves the point the camera looks at and keeps the user's offset from it (their orbit and
zoom). While a user orbits or zooms (their camera reports an offset other than the one written
last), the camera is left to them for USER_HOLD seconds: a write in between would cancel the
motion their viewer is still smoothing (camera-controls damps every drag and wheel step), which is
why orbit and zoom did nothing while following at 30 Hz.

A new browser is framed first: its camera is placed at CAMERA_OFFSET from the robot. A slow page
reports its camera seconds after it connects (software WebGL: 5-10 s), so the framing window
starts at its first report, not at the connection.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
import viser
from viser._messages import SetCameraLookAtMessage, SetCameraPositionMessage

from app.ui.wire.rota import Rota

#: Camera position relative to the point it looks at (behind-right of the robot, above) [m].
CAMERA_OFFSET = np.array([-0.25, -1.6, 1.15])
#: Follow camera: time constant of its approach to the robot [s] (smooths the arm's swing).
FOLLOW_TAU = 1.1
#: After its first camera report, a new client is held at CAMERA_OFFSET until it reports that view,
#: at most FRAMING_SECONDS; reports in the first FRAMING_SETTLE seconds do not count (they can
#: predate the placement: the server's copy matches at once, then a late report of the page's
#: default view arrives and would be kept).
FRAMING_SECONDS, FRAMING_SETTLE = 10.0, 1.0
#: A client that has not reported its camera this long after connecting is no longer waited for [s].
FRAMING_WAIT = 120.0
#: After the user last moved their view, following waits this long before it moves the camera [s]
#: (longer than the gap between two frames of a slow page, or its next frame cancels the drag).
USER_HOLD = 1.5
#: A reported offset this far [m] from the one written (and from the two half-applied writes, see
#: `_steer`) is the user's. Small: each write cancels the motion the page is still smoothing, so the
#: first report after a drag or wheel step shows only a few centimetres of it.
USER_MOVE = 0.003


def translate(camera: viser.CameraHandle, shift: np.ndarray) -> None:
    """Move a camera and the point it looks at by `shift` [m]: what `camera.position = ...` does.

    viser's setter recomputes the camera's orientation from scratch (a rotation built from matrices,
    about 0.2 ms) although a translation leaves it as it is; at 30 Hz per viewer that was most of
    what a viewer of the shared run cost (benchmarks/bench_presenter.py). The two messages are the
    setter's, queued one after the other.
    """
    state = camera._state
    connection = state.client._websock_connection
    position = np.asarray(state.position, dtype=float) + shift
    look_at = np.asarray(state.look_at, dtype=float) + shift
    state.position, state.look_at = position, look_at
    connection.queue_message(SetCameraPositionMessage((float(position[0]), float(position[1]), float(position[2]))))
    connection.queue_message(SetCameraLookAtMessage((float(look_at[0]), float(look_at[1]), float(look_at[2]))))
    state.update_timestamp = time.time()


def _norm(v: np.ndarray) -> float:
    return float(np.linalg.norm(v))


@dataclass
class _Viewer:
    """What the camera keeps per browser."""

    connected: float  #: when it connected [s]
    settle: float | None = None  #: framing: reports before this do not count (None: not reported yet)
    until: float | None = None  #: framing ends at the latest then (None: framed, or never framed)
    written: np.ndarray | None = None  #: the offset the camera is kept at (the user's, once they moved)
    shift: np.ndarray | None = None  #: how far the last write moved the camera [m]
    held_until: float = 0.0  #: the user moved their view: no writes before this
    hooked: bool = False  #: its reports reach `_report`


class FollowCamera:
    """Steers the cameras of the browsers that follow the robot (called from the render loop)."""

    def __init__(self, viewers: Callable[[], Iterable[tuple[viser.ClientHandle, bool]]]) -> None:
        self._viewers = viewers
        self.clock: Callable[[], float] = time.monotonic  #: seconds (tests replace it)
        self.look: np.ndarray | None = None  #: the smoothed point the cameras look at
        self._generation = -1
        self._time = 0.0
        self.clients: dict[int, _Viewer] = {}
        self.pinned: set[int] = set()  #: clients whose camera stays put (they pull on the robot)
        self.drivers: set[int] = set()  #: clients followed at every update (the teacher); the others in turn
        self.writes_per_call = 1 << 30  #: viewers besides the drivers steered per update (app.ui.wire.rota)
        self._rota = Rota()

    def frame(self, client: viser.ClientHandle) -> None:
        """Place a new client's camera at CAMERA_OFFSET from the robot once it reports its camera."""
        viewer = _Viewer(connected=self.clock(), until=math.inf)
        self.clients[client.client_id] = viewer
        self._hook(client, viewer)

    def forget(self, client_id: int) -> None:
        """A client left."""
        self.clients.pop(client_id, None)

    @property
    def framing(self) -> dict[int, _Viewer]:
        """The clients being framed now."""
        return {cid: v for cid, v in self.clients.items() if v.until is not None}

    def update(self, target: np.ndarray, generation: int) -> None:
        """Move every following camera toward `target` (a reset, new `generation`, jumps there)."""
        now = self.clock()
        if self.look is None or generation != self._generation:
            self.look, self._generation = np.asarray(target, dtype=float), generation
        else:
            gain = 1.0 - math.exp(-min(now - self._time, 1.0) / FOLLOW_TAU)
            self.look = self.look + gain * (target - self.look)
        self._time = now
        viewers = list(self._viewers())
        ahead = [v for v in viewers if v[0].client_id in self.drivers]
        others = [v for v in viewers if v[0].client_id not in self.drivers]
        for client, wants in ahead + self._rota.turn(others, self.writes_per_call):
            viewer = self.clients.get(client.client_id)
            if viewer is None:
                viewer = self.clients[client.client_id] = _Viewer(connected=now)
            self._hook(client, viewer)
            if client.client_id in self.pinned:
                continue
            try:
                self._steer(client.camera, viewer, wants, now)
            except (AssertionError, ValueError):
                # the camera has not reported yet; a page that never does is not waited for
                if viewer.until is not None and now - viewer.connected > FRAMING_WAIT:
                    viewer.until = None

    # -- reports from the page (viser's event loop) and writes (the render loop) ------------------
    def _hook(self, client: viser.ClientHandle, viewer: _Viewer) -> None:
        """Have every camera report of the page reach `_report` (the render loop samples too seldom:
        the report that shows a user's drag is followed by one that shows the next write)."""
        if viewer.hooked:
            return
        viewer.hooked = True

        async def report(camera: viser.CameraHandle) -> None:
            state = camera._state  # the report as received (the properties assert; this never does)
            self._report(viewer, np.asarray(state.position) - np.asarray(state.look_at))

        client.camera.on_update(report)

    def _report(self, viewer: _Viewer, offset: np.ndarray) -> None:
        now = self.clock()
        if viewer.until is not None:
            if viewer.settle is not None and now > viewer.settle and np.allclose(offset, CAMERA_OFFSET, atol=0.05):
                viewer.until = None  # the page shows the framed view: framing is done
            return
        if viewer.written is not None and self._user_moved(viewer, offset):
            viewer.held_until = now + USER_HOLD  # the user orbits or zooms: leave the camera to them
            viewer.written = offset  # and keep their view from now on

    def _steer(self, camera: viser.CameraHandle, viewer: _Viewer, wants: bool, now: float) -> None:
        assert self.look is not None
        offset = np.asarray(camera.position, dtype=float) - np.asarray(camera.look_at, dtype=float)
        if viewer.until is not None and viewer.settle is None:  # its first report: frame from now
            viewer.settle, viewer.until = now + FRAMING_SETTLE, now + FRAMING_SECONDS
        if viewer.until is not None and now >= viewer.until:
            viewer.until = None
        if viewer.until is not None:
            if np.allclose(offset, CAMERA_OFFSET, rtol=0.0, atol=1e-9):  # framed already: only follow
                translate(camera, self.look + CAMERA_OFFSET - np.asarray(camera.position, dtype=float))
            else:
                camera.position = self.look + CAMERA_OFFSET  # moves look_at along (viser keeps the offset)
                camera.look_at = self.look
            viewer.written = CAMERA_OFFSET.copy()
            return
        if not wants:
            viewer.written = None  # following again starts from the view the user has then
            return
        if viewer.written is None:
            viewer.written = offset
        if now < viewer.held_until:
            return
        shift = self.look + viewer.written - np.asarray(camera.position, dtype=float)
        if float(np.max(np.abs(shift))) > 1e-3:
            translate(camera, shift)
            viewer.shift = shift

    @staticmethod
    def _user_moved(viewer: _Viewer, offset: np.ndarray) -> bool:
        """Whether the page reports an offset the server did not write.

        A write is two messages (position, then look_at); a report the page sends between the two
        is off by the write's shift, which is the robot's motion, not the user's.
        """
        assert viewer.written is not None
        d = offset - viewer.written
        candidates = [d] if viewer.shift is None else [d, d - viewer.shift, d + viewer.shift]
        return min(_norm(c) for c in candidates) > USER_MOVE
