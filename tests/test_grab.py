"""The pointer of a drag, seen through the camera, on the force's plane (app.ui.view.grab)."""

from __future__ import annotations

import numpy as np
import pytest

from app.ui.view.grab import MAX_REACH, on_plane, reach


def test_the_pointer_is_taken_where_its_ray_meets_the_plane() -> None:
    camera = np.array([0.0, -2.0, 1.5])
    seen = np.array([1.0, 0.0, 0.4])  # a point on the end-effector's plane z = 0.4
    # any point on the ray from the camera through it is the same pointer
    for s in (0.3, 0.7, 1.0, 1.6):
        assert on_plane(camera, camera + s * (seen - camera), 0.4) == pytest.approx(seen[:2])


def test_a_ray_that_never_meets_the_plane_keeps_the_point_viser_gave() -> None:
    camera = np.array([0.0, -2.0, 0.4])
    assert on_plane(camera, np.array([1.0, 0.0, 0.4005]), 0.4) == pytest.approx([1.0, 0.0])  # grazing
    assert on_plane(camera, np.array([1.0, 0.0, 0.9]), 0.4) == pytest.approx([1.0, 0.0])  # looking up, away


def test_reach_caps_the_pointer_distance() -> None:
    grab = np.array([1.0, 1.0])
    assert reach(grab, np.array([1.5, 1.0])) == pytest.approx([1.5, 1.0])
    far = reach(grab, np.array([101.0, 1.0]))
    assert far == pytest.approx([1.0 + MAX_REACH, 1.0])
