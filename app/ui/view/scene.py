"""The 3D scene: the URDF robot driven by the simulation, force arrows, paths, trails, drag handle.

World frame = the paper's: x, y on the ground, z up. The robot is `viser.extras.ViserUrdf` on the
URDF the dynamics were built from, so what is drawn is what is simulated.

A scene lives in one scope: the server's (every browser sees it: open and presenter modes) or one
client's (lab mode: each student their own). The drag handle is a separate `DragHandle`, so in
presenter mode only the teacher's browser gets one while everybody sees the scene.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
import viser
from viser.extras import ViserUrdf

from app.control.references import make_reference
from app.model.robot import PAPER_JOINTS, RobotModel
from app.sim.recorder import COLUMN_INDEX as C
from app.sim.recorder import DRAWN_COLUMNS
from app.ui.run.snapshot import Snapshot, TwinSnapshot
from app.ui.view.camera import FollowCamera
from app.ui.view.drag_handle import DragEvents, DragHandle
from app.ui.view.fast_writes import write_points, write_position, write_wxyz

#: Force arrows: metres of arrow per newton (10 cm = 10 N).
ARROW_SCALE = 0.01
#: Trails show the last this many seconds; desired paths this far behind and ahead.
TRAIL_SECONDS, PATH_AHEAD = 10.0, 10.0
#: At most this many points per trail or path.
TRAIL_POINTS = 200

RED, BLUE = (220, 40, 40), (30, 90, 220)
EE_TRAIL, EE_PATH = (120, 60, 170), (200, 170, 235)
BASE_TRAIL, BASE_PATH = (60, 60, 60), (150, 190, 225)
SPRING = (240, 180, 0)
#: The comparison twin: translucent orange, RGBA in 0-1 (drawn through, so the real robot stays in front).
TWIN_COLOR, TWIN_TRAIL = (0.95, 0.50, 0.12, 0.35), (232, 116, 28)

# The render loop may write to a tab that closed a moment ago (its session is torn down right
# after); viser drops those messages and warns once per connection.
warnings.filterwarnings("ignore", message=r"Queued a \w+ on a closed connection")

_Q_COLUMNS = [C[name] for name in ("x_c", "y_c", "phi", "theta_r", "theta_l", "theta_1", "theta_2")]
_DRAWN = [C[name] for name in DRAWN_COLUMNS]  #: what a pose, its arrows' origin and the camera are drawn from

#: Where the scene lives: the server (shared by every browser) or one client.
Target = viser.ViserServer | viser.ClientHandle


def _segments(points: np.ndarray) -> np.ndarray:
    """(n, 3) polyline -> (n-1, 2, 3) line segments (at least one, possibly degenerate)."""
    if points.shape[0] < 2:
        points = np.repeat(points[:1] if points.shape[0] else np.zeros((1, 3)), 2, axis=0)
    return np.stack([points[:-1], points[1:]], axis=1)


def _polyline(x: np.ndarray, y: np.ndarray, z: float, n: int = TRAIL_POINTS) -> np.ndarray:
    step = max(1, int(np.ceil(x.shape[0] / n)))
    idx = np.arange(x.shape[0] - 1, -1, -step)[::-1]
    return np.stack([x[idx], y[idx], np.full(idx.shape, z)], axis=1)


def _quat_mul(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    """Hamilton product of two wxyz quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


class JointFrames:
    """Writes the robot's joint frames from a configuration, only the ones that moved.

    `ViserUrdf.update_cfg` recomputes and re-sends every frame's full pose through yourdfpy's
    forward kinematics (~3 ms a call here, the largest cost of a 30 Hz scene); a joint only
    turns (revolute) or slides (prismatic) about its fixed origin, so its frame is origin ∘ motion
    and only the part that changes is sent. Falls back to `update_cfg` for joint types it does not
    know (a test holds it against `update_cfg`).
    """

    def __init__(self, urdf: ViserUrdf) -> None:
        self.urdf = urdf
        self._joints: list[tuple[int, Any, str, tuple[float, ...], np.ndarray, np.ndarray]] | None = []
        self._last: np.ndarray | None = None
        try:
            model = urdf._urdf
            names = list(model.actuated_joint_names)
            scale = float(urdf._scale)
            pairs = list(zip(urdf._joint_map_values, urdf._joint_frames, strict=True))
        except (AttributeError, ValueError):  # another viser version: use its own update
            self._joints = None
            return
        from viser import transforms as vtf

        for joint, frame in pairs:
            if joint.type == "fixed":
                continue
            if joint.type not in ("revolute", "continuous", "prismatic") or joint.mimic is not None:
                self._joints = None
                return
            origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
            axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)
            axis = axis / np.linalg.norm(axis)
            q_origin = tuple(float(v) for v in vtf.SO3.from_matrix(origin[:3, :3]).wxyz)
            if joint.type == "prismatic":
                axis = origin[:3, :3] @ axis * scale  # parent-frame direction of the slide
            self._joints.append((names.index(joint.name), frame, joint.type, q_origin, axis, origin[:3, 3] * scale))

    def update(self, cfg: np.ndarray) -> None:
        """Show configuration `cfg` (ViserUrdf's actuated-joint order)."""
        if self._joints is None:
            self.urdf.update_cfg(cfg)
            return
        last = self._last
        for i, frame, kind, q_origin, axis, p_origin in self._joints:
            value = float(cfg[i])
            if last is not None and value == last[i]:
                continue
            if kind == "prismatic":
                p = p_origin + axis * value
                write_position(frame, (float(p[0]), float(p[1]), float(p[2])))
            else:
                half = 0.5 * value
                s = math.sin(half)
                ax, ay, az = float(axis[0]), float(axis[1]), float(axis[2])
                write_wxyz(frame, _quat_mul(q_origin, (math.cos(half), s * ax, s * ay, s * az)))
        self._last = np.array(cfg, dtype=float)


class TwinRobot:
    """The comparison twin: a translucent copy of the robot and its end-effector trail.

    Made on first use and then only hidden or shown (under one root frame): a class toggling the
    comparison does not re-send the meshes, and no scene nodes pile up.
    """

    def __init__(self, target: Target, robot: RobotModel, cfg_order: list[int], ee_height: float) -> None:
        self.root = target.scene.add_frame("/twin", show_axes=False)
        self.urdf = ViserUrdf(target, robot.urdf_path, root_node_name="/twin", mesh_color_override=TWIN_COLOR)
        self._cfg_order = cfg_order
        self.ee_height = ee_height
        self.urdf.update_cfg(np.zeros(len(cfg_order)))
        self.joints = JointFrames(self.urdf)
        self.trail = target.scene.add_line_segments(
            "/twin_trail/ee", np.zeros((1, 2, 3)), TWIN_TRAIL, thickness=3.0, thickness_units="screen"
        )

    def update(self, row: np.ndarray) -> None:
        """Pose from the twin's newest recorder row."""
        self.joints.update(row[_Q_COLUMNS][self._cfg_order])

    def update_trail(self, rows: np.ndarray, show: bool) -> None:
        """The twin end-effector's last TRAIL_SECONDS."""
        self.trail.visible = show
        if show and rows.shape[0] >= 2:
            rows = rows[rows[:, 0] >= rows[-1, 0] - TRAIL_SECONDS]
            write_points(self.trail, _segments(_polyline(rows[:, C["x_ee"]], rows[:, C["y_ee"]], self.ee_height)))

    @property
    def visible(self) -> bool:
        """Whether the twin is drawn."""
        return bool(self.root.visible)

    @visible.setter
    def visible(self, show: bool) -> None:
        if self.root.visible != show:
            self.root.visible = show
        if not show and self.trail.visible:
            self.trail.visible = False


class RobotScene:
    """Scene nodes of the live app and their per-frame updates (called from the render loop).

    Args:
        target: the server (a scene every browser sees) or one client (its own scene).
        robot: the robot the simulation runs (its URDF is drawn).
        drag: the drag handle's events, or None for a scene without a handle (presenter mode
            gives the handle to the unlocked browser only, see `DragHandle`).
        viewers: (client, follow?) for every browser whose camera this scene steers; default: the
            target client, or every client of the server, all following.
    """

    def __init__(
        self,
        target: Target,
        robot: RobotModel,
        drag: DragEvents | None = None,
        viewers: Callable[[], Iterable[tuple[viser.ClientHandle, bool]]] | None = None,
    ) -> None:
        scene = target.scene
        self.target = target
        self._viewers = viewers or self._default_viewers
        if isinstance(target, viser.ViserServer):  # lab mode: the server hides them for every client
            scene.world_axes.visible = False
        scene.set_up_direction("+z")
        self.ground = scene.add_grid(
            "/ground",
            infinite_grid=True,
            cell_size=0.25,
            section_size=1.0,
            cell_color=(215, 215, 215),
            section_color=(150, 150, 150),
            fade_distance=25.0,
            shadow_opacity=0.2,
        )
        self.robot = robot
        self.urdf = ViserUrdf(target, robot.urdf_path, root_node_name="/robot")
        names = self.urdf.get_actuated_joint_names()
        self._cfg_order = [PAPER_JOINTS.index(name) for name in names]
        self._q = np.zeros(7)
        self.urdf.update_cfg(self._q[self._cfg_order])  # ViserUrdf applies no configuration itself
        self.joints = JointFrames(self.urdf)
        self.ee_height = float(self.urdf._urdf.get_transform("end_effector", "world")[2, 3])
        zero = np.zeros((1, 2, 3))
        self.arrow_F = scene.add_arrows("/forces/F", zero, RED, shaft_radius=0.018, head_radius=0.042, head_length=0.1)
        self.arrow_F_hat = scene.add_arrows(
            "/forces/F_hat", zero, BLUE, shaft_radius=0.014, head_radius=0.034, head_length=0.085
        )

        def line(name: str, color: tuple[int, int, int], pixels: float) -> viser.LineSegmentsHandle:
            return scene.add_line_segments(name, np.zeros((1, 2, 3)), color, thickness=pixels, thickness_units="screen")

        self.ee_path = line("/paths/ee_desired", EE_PATH, 2.0)
        self.base_path = line("/paths/platform_desired", BASE_PATH, 3.0)
        self.ee_trail = line("/trails/ee", EE_TRAIL, 3.0)
        self.base_trail = line("/trails/platform", BASE_TRAIL, 3.0)
        self.spring = line("/spring", SPRING, 4.0)
        self.spring.visible = False
        self.drag_handle = None if drag is None else DragHandle(scene, self.ee_height, drag)
        self.extra_handles: dict[int, DragHandle] = {}  #: client id -> a client-scoped handle (presenter)
        self.twin: TwinRobot | None = None  #: the comparison twin's nodes, once one has run
        self.camera = FollowCamera(self._viewers)  #: every following browser's camera
        self._reference_name = ""
        self._reference = make_reference("paper")

    @property
    def handle(self) -> viser.IcosphereHandle:
        """The grab ball of this scene's own handle."""
        assert self.drag_handle is not None, "this scene has no drag handle of its own"
        return self.drag_handle.ball

    def _default_viewers(self) -> list[tuple[viser.ClientHandle, bool]]:
        if isinstance(self.target, viser.ClientHandle):
            return [(self.target, True)]
        return [(client, True) for client in self.target.get_clients().values()]

    # -- 30 Hz: robot, arrows, handle, camera ----------------------------------------------------
    def update_robot(self, snap: Snapshot, follow: bool = True) -> None:
        """Robot pose, force arrows, drag handle and spring, and the cameras (if `follow`)."""
        row = snap.row
        q = row[_Q_COLUMNS]
        if not np.isfinite(row[_DRAWN]).all():
            return  # a diverged row (nan or inf): the robot stays where it was last drawn
        if not np.array_equal(q, self._q):
            self._q = q
            self.joints.update(q[self._cfg_order])
        p_ee = np.array([row[C["x_ee"]], row[C["y_ee"]], self.ee_height])
        self._arrow(self.arrow_F, p_ee, row[C["f_x"]], row[C["f_y"]], 0.0)
        self._arrow(self.arrow_F_hat, p_ee, row[C["f_x_hat"]], row[C["f_y_hat"]], 0.05)
        held = snap.drag_handle
        if held is not None:  # drawn for everyone, whoever holds it: grab point -> pointer
            grab = p_ee + np.array([snap.drag_offset[0], snap.drag_offset[1], 0.0])
            pointer = np.array([held[0] + snap.drag_offset[0], held[1] + snap.drag_offset[1], self.ee_height])
            write_points(self.spring, _segments(np.array([grab, pointer])))
            self.spring.visible = True
        else:
            self.spring.visible = False
        handles = [h for h in (self.drag_handle, *self.extra_handles.values()) if h is not None]
        for handle in handles:
            handle.update(p_ee)
        self.camera.pinned = {h.holder for h in handles if h.holder is not None}
        if follow:
            self.follow(snap)

    def update_twin(self, twin: TwinSnapshot | None) -> None:
        """The comparison twin's pose; it is shown while a twin runs."""
        if twin is None:
            if self.twin is not None:
                self.twin.visible = False
            return
        if self.twin is None:
            self.twin = TwinRobot(self.target, self.robot, self._cfg_order, self.ee_height)
        self.twin.visible = True
        self.twin.update(twin.row)

    def _arrow(self, node: viser.ArrowsHandle, origin: np.ndarray, fx: float, fy: float, dz: float) -> None:
        vec = ARROW_SCALE * np.array([fx, fy, 0.0])
        length = float(np.hypot(vec[0], vec[1]))
        if length < 0.01 or not np.isfinite(length):
            node.visible = False
            return
        start = origin + np.array([0.0, 0.0, dz])
        head = min(float(node.head_radius) * 2.5, 0.5 * length)
        if abs(head - float(node.head_length)) > 0.1 * float(node.head_length):
            node.head_length = head
        write_points(node, np.array([[start, start + vec]]))
        node.visible = True

    def follow(self, snap: Snapshot) -> None:
        """Keep each following client's camera on the robot; the user's orbit and zoom are kept."""
        row = snap.row
        target = np.array(
            [0.5 * (row[C["x_p_d"]] + row[C["x_ee_d"]]), 0.5 * (row[C["y_p_d"]] + row[C["y_ee_d"]]), 0.15]
        )
        self.camera.update(target, snap.generation)

    def frame_robot(self, client: viser.ClientHandle) -> None:
        """Point a new client's camera at the robot (from its first camera report until it shows that view)."""
        self.camera.frame(client)

    @property
    def _framing(self) -> dict[int, object]:
        """The clients whose camera is being framed (tests)."""
        return dict(self.camera.framing)

    def forget(self, client_id: int) -> None:
        """A client left: drop what the scene keeps for it."""
        self.camera.forget(client_id)
        self.extra_handles.pop(client_id, None)

    # -- 10 Hz: trails; 2 Hz: desired paths ------------------------------------------------------
    def update_trails(self, rows: np.ndarray, show: bool) -> None:
        """The last TRAIL_SECONDS of the end-effector and platform (from recorder rows)."""
        for node in (self.ee_trail, self.base_trail):
            node.visible = show
        if not show or rows.shape[0] < 2:
            return
        rows = rows[rows[:, 0] >= rows[-1, 0] - TRAIL_SECONDS]
        write_points(self.ee_trail, _segments(_polyline(rows[:, C["x_ee"]], rows[:, C["y_ee"]], self.ee_height)))
        write_points(self.base_trail, _segments(_polyline(rows[:, C["x_p"]], rows[:, C["y_p"]], 0.012)))

    def update_paths(self, snap: Snapshot, show: bool) -> None:
        """The desired paths X_d(t) from TRAIL_SECONDS ago to PATH_AHEAD ahead."""
        for node in (self.ee_path, self.base_path):
            node.visible = show
        if not show:
            return
        name = snap.scenario.trajectory
        if name != self._reference_name:
            self._reference, self._reference_name = make_reference(name), name
        t = np.linspace(max(0.0, snap.t - TRAIL_SECONDS), snap.t + PATH_AHEAD, TRAIL_POINTS)
        X, _, _ = self._reference.sample(t)
        write_points(self.ee_path, _segments(_polyline(X[:, 0], X[:, 1], self.ee_height - 0.002)))
        write_points(self.base_path, _segments(_polyline(X[:, 2], X[:, 3], 0.008)))
