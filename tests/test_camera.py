"""The follow camera (app.ui.view.camera) against a stand-in for viser's camera handle: a slow page is
framed when it first reports (issue 11, A7), and a user's orbit or zoom is kept while following (A4)."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from viser._messages import SetCameraLookAtMessage, SetCameraPositionMessage

from app.ui.view.camera import CAMERA_OFFSET, FRAMING_SETTLE, USER_HOLD, FollowCamera


class FakeConnection:
    """viser's client connection as `app.ui.view.camera.translate` uses it: the camera messages it queues."""

    def __init__(self, camera: FakeCamera) -> None:
        self.camera = camera

    def queue_message(self, message: Any) -> None:
        if isinstance(message, SetCameraPositionMessage):
            self.camera.writes += 1
        elif not isinstance(message, SetCameraLookAtMessage):
            raise AssertionError(f"not a camera message: {message!r}")


class FakeState:
    """viser's camera state: what the page reported last, or what the server wrote since."""

    def __init__(self, camera: FakeCamera) -> None:
        self.position = np.array([3.0, 3.0, 3.0])  # a page's default view: far from the robot
        self.look_at = np.zeros(3)
        self.update_timestamp = 0.0
        self.client = SimpleNamespace(_websock_connection=FakeConnection(camera))


class FakeCamera:
    """viser's CameraHandle as the server sees it: unreadable until the page reports; setting the
    position moves look_at along (viser keeps the orientation)."""

    def __init__(self) -> None:
        self.reported = False
        self.writes = 0  #: position writes (the setter's, and `translate`'s messages)
        self.callbacks: list[Any] = []
        self._state = FakeState(self)

    def on_update(self, callback: Any) -> None:
        self.callbacks.append(callback)

    def report(self) -> None:
        """The page sends its camera (viser runs the async callbacks on its event loop)."""
        import asyncio

        self.reported = True
        for callback in self.callbacks:
            asyncio.run(callback(self))

    @property
    def position(self) -> np.ndarray:
        assert self.reported
        return self._state.position.copy()

    @position.setter
    def position(self, value: Any) -> None:
        value = np.asarray(value, dtype=float)
        self._state.look_at = self._state.look_at + (value - self._state.position)
        self._state.position = value
        self.writes += 1

    @property
    def look_at(self) -> np.ndarray:
        assert self.reported
        return self._state.look_at.copy()

    @look_at.setter
    def look_at(self, value: Any) -> None:
        self._state.look_at = np.asarray(value, dtype=float)

    def user_sets(self, offset: np.ndarray) -> None:
        """The user orbits/zooms: the page reports a new offset from the same look_at."""
        self._state.position = self._state.look_at + offset
        self.report()


class FakeClient:
    def __init__(self) -> None:
        self.client_id = 1
        self.camera = FakeCamera()


@pytest.fixture
def rig() -> tuple[FollowCamera, FakeClient, list[float]]:
    client = FakeClient()
    now = [0.0]
    camera = FollowCamera(lambda: [(client, True)])  # type: ignore[list-item]
    camera.clock = lambda: now[0]
    return camera, client, now


def test_a_page_that_reports_late_is_still_framed(rig: tuple[FollowCamera, FakeClient, list[float]]) -> None:
    camera, client, now = rig
    camera.frame(client)  # type: ignore[arg-type]
    target = np.array([1.0, 0.5, 0.15])
    for t in np.arange(0.0, 8.0, 0.1):  # software WebGL: the page reports after 8 s
        now[0] = t
        camera.update(target, 0)
    client.camera.report()
    now[0] = 8.0
    camera.update(target, 0)
    assert np.allclose(client.camera.position - client.camera.look_at, CAMERA_OFFSET)
    assert np.allclose(client.camera.look_at, target)
    now[0] = 8.0 + FRAMING_SETTLE + 0.1
    camera.update(target, 0)
    assert camera.framing, "the server's own write was taken for the page's report"
    client.camera.report()  # the page now reports the framed view: framing ends
    camera.update(target, 0)
    assert not camera.framing


def test_following_keeps_the_users_orbit_and_zoom(rig: tuple[FollowCamera, FakeClient, list[float]]) -> None:
    camera, client, now = rig
    client.camera.report()
    cam = client.camera
    for k in range(10):
        now[0] = 0.1 * k
        camera.update(np.array([0.1 * k, 0.0, 0.15]), 0)
    user = np.array([1.0, -0.5, 0.4])  # orbited round and zoomed in
    cam.user_sets(user)
    writes = cam.writes
    for k in range(10, 14):  # while the user's view moves, following does not write
        now[0] = 0.1 * k
        camera.update(np.array([0.1 * k, 0.0, 0.15]), 0)
        assert now[0] - 1.0 >= USER_HOLD or cam.writes == writes
    for k in range(14, 40):
        now[0] = 0.1 * k
        camera.update(np.array([0.1 * k, 0.0, 0.15]), 0)
    assert cam.writes > writes, "following stopped for good"
    assert np.allclose(cam.position - cam.look_at, user)  # the user's offset and distance kept
    assert camera.look is not None and np.allclose(cam.look_at, camera.look)  # and it still follows
    assert cam.look_at[0] > 1.5


def test_a_browser_pulling_on_the_robot_keeps_its_camera(rig: tuple[FollowCamera, FakeClient, list[float]]) -> None:
    camera, client, now = rig
    client.camera.report()
    camera.update(np.zeros(3), 0)
    camera.pinned = {client.client_id}  # it holds the grab ball
    writes = client.camera.writes
    for k in range(1, 20):
        now[0] = 0.1 * k
        camera.update(np.array([0.1 * k, 0.0, 0.15]), 0)
    assert client.camera.writes == writes
    camera.pinned = set()  # released: following again
    now[0] = 2.5
    camera.update(np.array([2.5, 0.0, 0.15]), 0)
    assert client.camera.writes > writes
