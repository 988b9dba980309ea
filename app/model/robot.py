"""Load the URDF into pinocchio and read the paper's geometry (Table 1) from it."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from app.errors import URDFError

#: Joint names in the paper's order of q = [x_c, y_c, phi, theta_r, theta_l, theta_1, theta_2].
PAPER_JOINTS: tuple[str, ...] = (
    "base_x",
    "base_y",
    "base_yaw",
    "wheel_right_joint",
    "wheel_left_joint",
    "arm_joint_1",
    "arm_joint_2",
)
#: Links the model reads geometry or inertia from.
REQUIRED_LINKS: tuple[str, ...] = (
    "platform",
    "wheel_right",
    "wheel_left",
    "link_1",
    "link_2",
    "end_effector",
)
EE_FRAME = "end_effector"
ARM_BASE_FRAME = "arm_joint_1"
#: Links whose inertia enters the dynamics, in the order of pinocchio's body parameters.
INERTIAL_JOINTS: tuple[str, ...] = (
    "base_yaw",
    "wheel_right_joint",
    "wheel_left_joint",
    "arm_joint_1",
    "arm_joint_2",
)


@dataclass(frozen=True)
class Geometry:
    """Kinematic parameters of Table 1, read from the URDF. Lengths in [m]."""

    r: float  #: wheel radius
    b: float  #: half the track (distance of each wheel from the platform's axis)
    d: float  #: distance from the wheel axle to the platform's centre of mass
    L_a: float  #: arm base ahead of the platform's centre of mass
    L_1: float  #: length of link 1
    L_2: float  #: length of link 2
    L_c1: float  #: centre of mass of link 1 from joint 1
    L_c2: float  #: centre of mass of link 2 from joint 2

    def as_array(self) -> np.ndarray:
        """[r, b, d, L_a, L_1, L_2]: the layout the compiled kernels take."""
        return np.array([self.r, self.b, self.d, self.L_a, self.L_1, self.L_2])


@dataclass(frozen=True)
class RobotModel:
    """The URDF as pinocchio sees it, with the paper's coordinate maps (read-only)."""

    urdf_path: Path
    model: pin.Model
    geometry: Geometry
    idx_q: tuple[int, ...]  #: pinocchio q index of each paper coordinate
    idx_v: tuple[int, ...]  #: pinocchio v index of each paper coordinate
    unbounded: tuple[bool, ...]  #: joint stored as (cos, sin) in pinocchio's q
    ee_frame_id: int
    arm_base_frame_id: int
    arm_limits: np.ndarray  #: rows theta_1, theta_2; columns lower, upper [rad]

    def to_pin_q(self, q: np.ndarray) -> np.ndarray:
        """Paper coordinates (7,) -> pinocchio configuration (nq,)."""
        q_pin = np.zeros(self.model.nq)
        for value, iq, ub in zip(q, self.idx_q, self.unbounded, strict=False):
            if ub:
                q_pin[iq] = np.cos(value)
                q_pin[iq + 1] = np.sin(value)
            else:
                q_pin[iq] = value
        return q_pin

    def to_pin_v(self, q_dot: np.ndarray) -> np.ndarray:
        """Paper generalized velocities (7,) -> pinocchio velocity (nv,)."""
        v = np.zeros(self.model.nv)
        v[list(self.idx_v)] = q_dot
        return v

    def from_pin_matrix(self, m: np.ndarray) -> np.ndarray:
        """Reorder a pinocchio (nv x nv) matrix into the paper's coordinate order."""
        iv = list(self.idx_v)
        return m[np.ix_(iv, iv)]

    def from_pin_vector(self, v: np.ndarray) -> np.ndarray:
        """Reorder a pinocchio (nv,) vector into the paper's coordinate order."""
        return v[list(self.idx_v)]


def load_robot(urdf_path: str | Path | None = None) -> RobotModel:
    """Build the pinocchio model of the URDF and check it has the paper's structure."""
    if urdf_path is None:
        from robot_description import URDF_PATH

        urdf_path = URDF_PATH
    path = Path(urdf_path)
    if not path.is_file():
        raise URDFError(f"URDF not found: {path}")
    try:
        tree = ET.parse(path)
    except (ET.ParseError, OSError) as exc:
        raise URDFError(f"cannot read URDF {path}: {exc}") from exc
    _check_names(tree, path)  # before pinocchio, whose parse errors do not say what is missing
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (ValueError, RuntimeError) as exc:
        raise URDFError(f"cannot read URDF {path}: {exc}") from exc
    _check_structure(model, path)
    idx_q, idx_v, unbounded = [], [], []
    for name in PAPER_JOINTS:
        jid = model.getJointId(name)
        idx_q.append(model.idx_qs[jid])
        idx_v.append(model.idx_vs[jid])
        unbounded.append(model.nqs[jid] == 2)
    limits = np.array(
        [
            [model.lowerPositionLimit[model.idx_qs[model.getJointId(j)]] for j in ("arm_joint_1", "arm_joint_2")],
            [model.upperPositionLimit[model.idx_qs[model.getJointId(j)]] for j in ("arm_joint_1", "arm_joint_2")],
        ]
    ).T
    return RobotModel(
        urdf_path=path,
        model=model,
        geometry=_read_geometry(model, tree, path),
        idx_q=tuple(idx_q),
        idx_v=tuple(idx_v),
        unbounded=tuple(unbounded),
        ee_frame_id=model.getFrameId(EE_FRAME),
        arm_base_frame_id=model.getFrameId(ARM_BASE_FRAME),
        arm_limits=limits,
    )


def _check_names(tree: ET.ElementTree[ET.Element], path: Path) -> None:
    """Raise URDFError listing the expected and found joints and links."""
    root = tree.getroot()
    joints = [str(e.get("name")) for e in root.iter("joint")]
    links = [str(e.get("name")) for e in root.iter("link")]
    missing_j = [j for j in PAPER_JOINTS if j not in joints]
    missing_l = [n for n in REQUIRED_LINKS if n not in links]
    if missing_j or missing_l:
        raise URDFError(
            f"{path} is not the paper's mobile manipulator: missing joints {missing_j}, "
            f"missing links {missing_l}. Expected joints {list(PAPER_JOINTS)} and links "
            f"{list(REQUIRED_LINKS)}; found joints {joints} and links {links}."
        )


def _check_structure(model: pin.Model, path: Path) -> None:
    """Raise URDFError when a joint has the wrong type for the paper's model."""
    expected_types = {
        "base_x": ("JointModelPX",),
        "base_y": ("JointModelPY",),
        "base_yaw": ("JointModelRZ", "JointModelRUBZ"),
        "wheel_right_joint": ("JointModelRY", "JointModelRUBY"),
        "wheel_left_joint": ("JointModelRY", "JointModelRUBY"),
        "arm_joint_1": ("JointModelRZ", "JointModelRUBZ"),
        "arm_joint_2": ("JointModelRZ", "JointModelRUBZ"),
    }
    for name, allowed in expected_types.items():
        kind = model.joints[model.getJointId(name)].shortname()
        if kind not in allowed:
            raise URDFError(f"{path}: joint {name!r} is {kind}, expected one of {allowed}")


def _wheel_radius(tree: ET.ElementTree[ET.Element], path: Path) -> float:
    radii = []
    for link in tree.getroot().iter("link"):
        if link.get("name") in ("wheel_right", "wheel_left"):
            cyl = link.find("collision/geometry/cylinder")
            if cyl is None:
                raise URDFError(f"{path}: link {link.get('name')!r} needs a collision cylinder (its radius is r)")
            radii.append(float(cyl.get("radius", "nan")))
    if len(radii) != 2 or not np.isclose(radii[0], radii[1]) or not radii[0] > 0:
        raise URDFError(f"{path}: both wheels need the same positive collision radius, found {radii}")
    return radii[0]


def _read_geometry(model: pin.Model, tree: ET.ElementTree[ET.Element], path: Path) -> Geometry:
    """Table 1 from joint placements, inertial origins and the wheels' collision cylinders."""

    def placement(joint: str) -> np.ndarray:
        return np.asarray(model.jointPlacements[model.getJointId(joint)].translation)

    right, left = placement("wheel_right_joint"), placement("wheel_left_joint")
    if not (np.isclose(right[0], left[0]) and np.isclose(right[1], -left[1]) and left[1] > 0):
        raise URDFError(
            f"{path}: wheels must sit symmetrically on one axle, right at -y, left at +y; "
            f"found right {right.tolist()}, left {left.tolist()}"
        )
    arm1, arm2 = placement("arm_joint_1"), placement("arm_joint_2")
    ee = np.asarray(model.frames[model.getFrameId(EE_FRAME)].placement.translation)
    for what, vec in (("arm_joint_1", arm1), ("arm_joint_2", arm2), ("end_effector", ee)):
        if abs(vec[1]) > 1e-12:
            raise URDFError(f"{path}: {what} must lie on its parent's x axis, found y = {vec[1]}")
    lever1 = np.asarray(model.inertias[model.getJointId("arm_joint_1")].lever)
    lever2 = np.asarray(model.inertias[model.getJointId("arm_joint_2")].lever)
    # The planar model puts the platform's and wheels' centres of mass at their frames and the links'
    # on their x axes; a URDF that says otherwise would be simulated wrongly, so it is refused.
    for joint in ("base_yaw", "wheel_right_joint", "wheel_left_joint"):
        lever = np.asarray(model.inertias[model.getJointId(joint)].lever)
        if np.abs(lever[:2]).max() > 1e-12:
            raise URDFError(
                f"{path}: the body of {joint!r} has its centre of mass at {lever.tolist()}; the paper's model "
                "needs it at the frame origin (move the frame to the centre of mass)"
            )
    for joint, lever in (("arm_joint_1", lever1), ("arm_joint_2", lever2)):
        if abs(lever[1]) > 1e-12:
            raise URDFError(f"{path}: link of {joint!r} has its centre of mass off its x axis (y = {lever[1]})")
    return Geometry(
        r=_wheel_radius(tree, path),
        b=float(left[1]),
        d=float(-left[0]),
        L_a=float(arm1[0]),
        L_1=float(arm2[0]),
        L_2=float(ee[0]),
        L_c1=float(lever1[0]),
        L_c2=float(lever2[0]),
    )
