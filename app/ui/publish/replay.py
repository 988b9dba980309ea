"""The 3D replay of a recording: the live app's scene (app.ui.view.scene) recorded frame by frame.

A throwaway viser server on loopback holds a `RobotScene`; each frame poses it from one
recorder row and `insert_sleep`s to the next frame's time, and viser's scene serializer turns
the messages into its self-contained player page (`StateSerializer.as_html`: play/pause, a time
box, a scrub bar, a speed menu). No browser ever connects to that server.
"""

from __future__ import annotations

import contextlib
import io
import itertools
from collections.abc import Iterator

import numpy as np
import viser

from app.model.robot import RobotModel
from app.sim.recorder import COLUMN_INDEX as C
from app.sim.recorder import Recording
from app.sim.scenario import Scenario
from app.ui.run.snapshot import Snapshot
from app.ui.view.camera import CAMERA_OFFSET
from app.ui.view.scene import RobotScene, _segments

#: Scene frames per simulated second (at most one per recorder row).
FRAME_RATE = 30.0
#: Trails are re-sent every this many frames (the live app: 10 Hz against a 30 Hz robot).
TRAIL_EVERY = 3
#: The desired paths are drawn once, for the whole run, with at most this many points each.
PATH_POINTS = 2000


@contextlib.contextmanager
def _scratch_server() -> Iterator[viser.ViserServer]:
    """A viser server on a free loopback port, its banner silenced, stopped afterwards."""
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield server
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def frame_rows(t: np.ndarray, rate: float = FRAME_RATE) -> np.ndarray:
    """Indices of the rows drawn as frames: every k-th row (k log steps ~ 1/rate s), the last row included."""
    n = t.shape[0]
    if n < 2:
        return np.arange(n)
    log_dt = float(np.median(np.diff(t)))
    k = max(1, round(1.0 / (rate * log_dt)))
    idx = np.arange(0, n, k)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def _snapshot(row: np.ndarray, scenario: Scenario) -> Snapshot:
    """The part of a live Snapshot that RobotScene.update_robot reads, from one row."""
    return Snapshot(
        t=float(row[0]),
        row=row,
        scenario=scenario,
        paused=False,
        stop=None,
        speed=1.0,
        rtf=1.0,
        generation=0,
        psi_true=np.zeros(8),
        drag_handle=None,
        error=None,
    )


def _frame_camera(server: viser.ViserServer, rows: np.ndarray) -> None:
    """Start looking at the middle of everything the run visits, from the live app's direction."""
    xy = np.concatenate([rows[:, [C["x_c"], C["y_c"]]], rows[:, [C["x_ee"], C["y_ee"]]]])
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    centre = np.array([*(0.5 * (lo + hi)), 0.15])
    zoom = max(1.0, float(np.max(hi - lo)) / 1.4)
    server.initial_camera.look_at = centre
    server.initial_camera.position = centre + zoom * CAMERA_OFFSET


def _polyline(rows: np.ndarray, x: str, y: str, z: float) -> np.ndarray:
    step = max(1, int(np.ceil(rows.shape[0] / PATH_POINTS)))
    pick = rows[::step]
    return np.stack([pick[:, C[x]], pick[:, C[y]], np.full(pick.shape[0], z)], axis=1)


def _draw_paths(scene: RobotScene, rows: np.ndarray) -> None:
    """The desired paths of the whole run, once (the live app redraws a 20 s window instead)."""
    scene.ee_path.points = _segments(_polyline(rows, "x_ee_d", "y_ee_d", scene.ee_height - 0.002))
    scene.base_path.points = _segments(_polyline(rows, "x_p_d", "y_p_d", 0.008))
    scene.ee_path.visible = scene.base_path.visible = True


def replay_html(recording: Recording, scenario: Scenario, robot: RobotModel) -> str:
    """viser's player page with the recording as its animation (page time 0 = the first row's t)."""
    rows = recording.data
    frames = frame_rows(rows[:, 0])
    with _scratch_server() as server:
        scene = RobotScene(server, robot)
        _frame_camera(server, rows)
        _draw_paths(scene, rows)
        scene.update_robot(_snapshot(rows[0], scenario), follow=False)
        scene.update_trails(rows[:1], show=True)
        serializer = server.get_scene_serializer()  # starts from the scene as it is now
        for n, (i, j) in enumerate(itertools.pairwise(frames.tolist())):
            serializer.insert_sleep(float(rows[j, 0] - rows[i, 0]))
            scene.update_robot(_snapshot(rows[j], scenario), follow=False)
            if (n + 1) % TRAIL_EVERY == 0 or j == frames[-1]:
                scene.update_trails(rows[: j + 1], show=True)
        return serializer.as_html()
