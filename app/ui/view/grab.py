"""Pulling on the robot: a browser's pointer, seen through its camera, as a point on the force's plane.

The paper's external force is planar, so a drag pulls in the floor plane at the end-effector's
height. viser reports the pointer on a plane facing the camera (`SceneNodeDragEvent.end_position`);
the ray from the camera through that point meets the force's plane where the pointer is seen.
"""

from __future__ import annotations

import numpy as np

#: A pointer is never taken farther than this from the point grabbed [m] (a ray that grazes the
#: plane meets it kilometres away; F_max caps the force, this caps what is drawn).
MAX_REACH = 3.0
#: Rays this close to parallel with the plane (|direction_z| / |direction|) use the camera-plane point.
GRAZING = 0.02


def on_plane(camera: np.ndarray, point: np.ndarray, height: float) -> np.ndarray:
    """(x, y) where the ray from `camera` through `point` meets the plane z = `height`.

    A ray that never meets it ahead of the camera (parallel, or pointing away) gives `point`'s own
    (x, y): the pointer as viser placed it.
    """
    camera, point = np.asarray(camera, dtype=float), np.asarray(point, dtype=float)
    direction = point - camera
    norm = float(np.linalg.norm(direction))
    if norm == 0.0 or abs(direction[2]) < GRAZING * norm:
        return point[:2].copy()
    s = (height - camera[2]) / direction[2]
    if s <= 0.0:
        return point[:2].copy()
    return (camera + s * direction)[:2]


def reach(grab: np.ndarray, pointer: np.ndarray, limit: float = MAX_REACH) -> np.ndarray:
    """`pointer`, moved toward `grab` to at most `limit` from it."""
    d = np.asarray(pointer, dtype=float) - np.asarray(grab, dtype=float)
    n = float(np.linalg.norm(d))
    return np.asarray(pointer, dtype=float) if n <= limit else np.asarray(grab, dtype=float) + d * (limit / n)
