"""The grab ball: a translucent ball around the end-effector that a browser presses on and pulls.

The scene (app.ui.view.scene) owns one for the browsers that may pull (presenter mode: the unlocked
teacher's only); where the pointer is seen on the force's plane is `app.ui.view.grab`'s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import viser

from app.ui.view.fast_writes import write_position
from app.ui.view.grab import on_plane, reach

#: The grab target: a ball of HANDLE_COLOR (nothing else is magenta) around the end-effector,
#: GRAB_RADIUS [m] (generous: pressed anywhere on it, a pull takes hold), drawn at GRAB_OPACITY
#: (the arm and the force arrows inside stay visible; a hidden node cannot be grabbed in viser).
HANDLE_COLOR = (230, 30, 200)
GRAB_RADIUS, GRAB_OPACITY = 0.15, 0.22


@dataclass
class DragEvents:
    """What the handle reports: grab, move (spring anchor x, y; grab point − end-effector), release."""

    start: Callable[[], None]
    move: Callable[[np.ndarray, np.ndarray], None]
    end: Callable[[], None]


class DragHandle:
    """A translucent ball around the end-effector: press on it and pull, a spring pulls; release drops it.

    The pointer is taken on the floor plane at the end-effector's height (`app.ui.view.grab`), the spring
    runs from the point grabbed to it: F = k_s (pointer − grab point), whatever the ball's size. The
    browser's camera stays put while it is held (viser locks the page's controls; `holder` tells the
    follow camera to leave that browser alone).
    """

    def __init__(self, scene: viser.SceneApi, ee_height: float, events: DragEvents) -> None:
        self.ee_height = ee_height
        self.ball = scene.add_icosphere(
            "/drag_handle",
            radius=GRAB_RADIUS,
            color=HANDLE_COLOR,
            opacity=GRAB_OPACITY,
            subdivisions=3,
            cast_shadow=False,
            receive_shadow=False,
            position=(0.0, 0.0, ee_height),
        )
        self.centre = np.array([0.0, 0.0, ee_height])  #: where the ball was put last
        self.holder: int | None = None  #: the client holding it, or None
        self.offset = np.zeros(2)  #: grab point − ball centre, in the plane, at the grab

        @self.ball.on_drag
        async def _(event: viser.SceneNodeDragEvent[viser.IcosphereHandle]) -> None:
            # async: runs on viser's event loop in arrival order, so a late "update" can never
            # follow the "end" (thread-pool callbacks may run out of order).
            if event.phase == "start":
                camera = _camera_position(event.client)
                grab = on_plane(camera, np.asarray(event.start_position), self.ee_height)
                self.offset = grab - self.centre[:2]
                self.holder = event.client_id
                events.start()
                events.move(self.centre[:2].copy(), self.offset.copy())
            elif event.phase == "end":
                self.holder = None
                events.end()
            elif self.holder is not None:
                camera = _camera_position(event.client)
                pointer = on_plane(camera, np.asarray(event.end_position), self.ee_height)
                grab = self.centre[:2] + self.offset
                events.move(reach(grab, pointer) - self.offset, self.offset.copy())

    @property
    def dragging(self) -> bool:
        """Whether a browser holds it."""
        return self.holder is not None

    @property
    def visible(self) -> bool:
        """Whether it is shown (and can be grabbed)."""
        return bool(self.ball.visible)

    @visible.setter
    def visible(self, shown: bool) -> None:
        self.ball.visible = shown

    def update(self, p_ee: np.ndarray) -> None:
        """Stay around the end-effector (moved once it is 0.1 mm away)."""
        c = self.centre
        x, y, z = float(p_ee[0]), float(p_ee[1]), float(p_ee[2])
        if abs(x - c[0]) > 1e-4 or abs(y - c[1]) > 1e-4 or abs(z - c[2]) > 1e-4:
            self.centre = np.array([x, y, z])
            write_position(self.ball, (x, y, z))

    def remove(self) -> None:
        """Take the ball out of the scene."""
        self.ball.remove()


def _camera_position(client: viser.ClientHandle) -> np.ndarray:
    """Where a client's camera is (the server's copy of its last report)."""
    return np.asarray(client.camera._state.position, dtype=float)
