"""The robot description: its numbers are the paper's Tables 1 and 2, its frames follow the paper's
conventions, and a broken description is refused with a message that says what is wrong.

The URDF is parsed here with xml.etree, independently of `load_robot`, and compared with the tables
typed in below.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from app.errors import URDFError
from app.model.dynamics import plant_model
from app.model.parameters import PSI_NAMES, psi_from_model
from app.model.robot import load_robot
from robot_description import PACKAGE_PATH, URDF_PATH

#: Table 1, kinematic parameters [m], as printed (2b is the track).
TABLE_1 = {"r": 0.0508, "2b": 0.364, "d": 0.116, "L_1": 0.514, "L_2": 0.362, "L_a": 0.1, "L_c1": 0.252, "L_c2": 0.243}
#: Table 2, dynamic parameters [kg], [kg m^2], as printed.
TABLE_2 = {
    "m_w": 0.159,
    "m_c": 17.25,
    "m_1": 2.56,
    "m_2": 1.07,
    "I_w": 0.0002,
    "I_c": 0.297,
    "I_1": 0.148,
    "I_2": 0.0228,
}
#: link -> (mass symbol, inertia symbol, spin axis, centre of mass along x)
INERTIAL_LINKS = {
    "platform": ("m_c", "I_c", "izz", 0.0),
    "wheel_right": ("m_w", "I_w", "iyy", 0.0),
    "wheel_left": ("m_w", "I_w", "iyy", 0.0),
    "link_1": ("m_1", "I_1", "izz", TABLE_1["L_c1"]),
    "link_2": ("m_2", "I_2", "izz", TABLE_1["L_c2"]),
}
INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def floats(text: str | None) -> list[float]:
    return [float(v) for v in (text or "0 0 0").split()]


@pytest.fixture(scope="module")
def urdf() -> ET.Element:
    return ET.parse(URDF_PATH).getroot()


def element(root: ET.Element, tag: str, name: str) -> ET.Element:
    found = [e for e in root.findall(tag) if e.get("name") == name]
    assert len(found) == 1, f"expected one <{tag} name={name!r}>, found {len(found)}"
    return found[0]


def child(parent: ET.Element, tag: str) -> ET.Element:
    """The parent's one <tag> child (fails the test when it is missing)."""
    found = parent.find(tag)
    assert found is not None, f"<{parent.tag} name={parent.get('name')!r}> has no <{tag}>"
    return found


# -- numbers ------------------------------------------------------------------------------------
def test_link_inertias_are_table_2(urdf):
    """Masses and inertias exactly as printed; every inertia not in the paper is 0 (planar motion)."""
    for link, (mass, inertia, axis, com_x) in INERTIAL_LINKS.items():
        inertial = element(urdf, "link", link).find("inertial")
        assert inertial is not None, link
        assert float(child(inertial, "mass").get("value", "nan")) == TABLE_2[mass], link
        tensor = {k: float(child(inertial, "inertia").get(k, "nan")) for k in INERTIA_KEYS}
        assert tensor == {k: (TABLE_2[inertia] if k == axis else 0.0) for k in INERTIA_KEYS}, link
        origin = child(inertial, "origin")
        assert floats(origin.get("xyz")) == [com_x, 0.0, 0.0], link
        assert floats(origin.get("rpy")) == [0.0, 0.0, 0.0], link


def test_only_the_papers_bodies_have_mass(urdf, robot):
    """Caster, end-effector and the planar root's helper links carry no inertia."""
    with_inertia = {e.get("name") for e in urdf.findall("link") if e.find("inertial") is not None}
    assert with_inertia == set(INERTIAL_LINKS)
    expected = TABLE_2["m_c"] + 2 * TABLE_2["m_w"] + TABLE_2["m_1"] + TABLE_2["m_2"]
    assert pin.computeTotalMass(robot.model) == pytest.approx(expected, rel=1e-15)


def test_psi_of_the_urdf_is_table_2(robot):
    np.testing.assert_array_equal(psi_from_model(robot.model), [TABLE_2[name] for name in PSI_NAMES])


def test_geometry_is_table_1(robot):
    g = robot.geometry
    assert g.b == TABLE_1["2b"] / 2 == 0.182  # b is half the track
    for name in ("r", "d", "L_1", "L_2", "L_a", "L_c1", "L_c2"):
        assert getattr(g, name) == TABLE_1[name], name
    np.testing.assert_array_equal(g.as_array(), [g.r, g.b, g.d, g.L_a, g.L_1, g.L_2])


# -- frames and conventions -----------------------------------------------------------------------
#: joint -> (type, parent, axis, planar offset (x, y) of its origin in the parent frame)
JOINTS = {
    "base_x": ("prismatic", "world", [1, 0, 0], (0.0, 0.0)),
    "base_y": ("prismatic", "base_x_link", [0, 1, 0], (0.0, 0.0)),
    "base_yaw": ("continuous", "base_y_link", [0, 0, 1], (0.0, 0.0)),
    "wheel_right_joint": ("continuous", "platform", [0, 1, 0], (-TABLE_1["d"], -TABLE_1["2b"] / 2)),
    "wheel_left_joint": ("continuous", "platform", [0, 1, 0], (-TABLE_1["d"], TABLE_1["2b"] / 2)),
    "arm_joint_1": ("revolute", "platform", [0, 0, 1], (TABLE_1["L_a"], 0.0)),
    "arm_joint_2": ("revolute", "link_1", [0, 0, 1], (TABLE_1["L_1"], 0.0)),
    "ee_joint": ("fixed", "link_2", None, (TABLE_1["L_2"], 0.0)),
}


def test_joints_frames_and_axes(urdf):
    """Planar root at the platform CoM; wheels at (-d, -/+b); arm base L_a ahead; tool L_2 along link 2."""
    for name, (kind, parent, axis, (x, y)) in JOINTS.items():
        joint = element(urdf, "joint", name)
        assert joint.get("type") == kind, name
        assert child(joint, "parent").get("link") == parent, name
        origin = child(joint, "origin")
        assert floats(origin.get("xyz"))[:2] == [x, y], name
        assert floats(origin.get("rpy")) == [0.0, 0.0, 0.0], name  # no hidden frame rotations
        if axis is not None:
            assert floats(child(joint, "axis").get("xyz")) == axis, name


def test_angle_conventions(robot, plant):
    """theta_1, theta_2 relative and counter-clockwise about +z; the right wheel is at -y."""
    model, data = robot.model, robot.model.createData()
    phi, t1, t2 = 0.3, 0.4, 0.5
    q = np.array([0.2, -0.1, phi, 0.0, 0.0, t1, t2])
    pin.forwardKinematics(model, data, robot.to_pin_q(q))
    pin.updateFramePlacements(model, data)

    def xy(jid: int) -> np.ndarray:
        return data.oMi[jid].translation[:2]

    base, elbow = xy(model.getJointId("arm_joint_1")), xy(model.getJointId("arm_joint_2"))
    ee = data.oMf[robot.ee_frame_id].translation[:2]
    direction = [np.arctan2(*(p[::-1])) for p in (elbow - base, ee - elbow)]
    np.testing.assert_allclose(direction, [phi + t1, phi + t1 + t2], atol=1e-14)
    right = xy(model.getJointId("wheel_right_joint")) - q[:2]
    left = xy(model.getJointId("wheel_left_joint")) - q[:2]
    heading, lateral = np.array([np.cos(phi), np.sin(phi)]), np.array([-np.sin(phi), np.cos(phi)])
    g = robot.geometry
    np.testing.assert_allclose([right @ heading, right @ lateral], [-g.d, -g.b], atol=1e-15)
    np.testing.assert_allclose([left @ heading, left @ lateral], [-g.d, g.b], atol=1e-15)
    np.testing.assert_allclose(plant.extended_task(q)[2:], q[:2] + g.L_a * heading, atol=1e-15)


def test_heights_are_irrelevant_to_the_planar_dynamics(robot, plant, states, tmp_path):
    """Joint heights are chosen for looks: moving them changes neither h(q) nor M(q)."""
    root = ET.parse(URDF_PATH).getroot()
    for name, z in (("base_yaw", 0.3), ("arm_joint_1", 0.5), ("arm_joint_2", -0.2), ("wheel_left_joint", 0.01)):
        origin = child(element(root, "joint", name), "origin")
        x, y, _ = floats(origin.get("xyz"))
        origin.set("xyz", f"{x!r} {y!r} {z!r}")
    path = tmp_path / "tall.urdf"
    ET.ElementTree(root).write(path)
    tall = plant_model(load_robot(path))
    for q, eta_dot in states[:4]:
        np.testing.assert_allclose(tall.inertia_matrix(q), plant.inertia_matrix(q), atol=1e-13)
        np.testing.assert_allclose(tall.extended_task(q), plant.extended_task(q), atol=1e-15)
        np.testing.assert_allclose(
            tall.reduced_dynamics(q, eta_dot).C_c, plant.reduced_dynamics(q, eta_dot).C_c, atol=1e-13
        )


def test_readme_documents_every_table_value():
    readme = (PACKAGE_PATH / "README.md").read_text()
    for table in (TABLE_1, TABLE_2):
        for symbol, value in table.items():
            assert f"{value:g}" in readme, f"{symbol} = {value} is not in robot_description/README.md"


# -- errors -------------------------------------------------------------------------------------
def write_variant(tmp_path: Path, edit) -> Path:
    """A copy of the shipped URDF with edit(root) applied."""
    root = ET.parse(URDF_PATH).getroot()
    edit(root)
    path = tmp_path / "variant.urdf"
    ET.ElementTree(root).write(path)
    return path


def test_renamed_joint_is_refused_listing_expected_and_found(tmp_path):
    path = write_variant(tmp_path, lambda root: element(root, "joint", "arm_joint_2").set("name", "elbow"))
    with pytest.raises(URDFError) as info:
        load_robot(path)
    message = str(info.value)
    assert "missing joints ['arm_joint_2']" in message
    assert "Expected joints" in message and "found joints" in message and "'elbow'" in message


def test_removed_arm_link_2_is_refused_listing_expected_and_found(tmp_path):
    """Cutting link 2 (joint, link and the end-effector below it) leaves a valid URDF of the wrong robot."""

    def cut(root: ET.Element) -> None:
        for tag, name in (
            ("joint", "arm_joint_2"),
            ("link", "link_2"),
            ("joint", "ee_joint"),
            ("link", "end_effector"),
        ):
            root.remove(element(root, tag, name))

    with pytest.raises(URDFError) as info:
        load_robot(write_variant(tmp_path, cut))
    message = str(info.value)
    assert "missing joints ['arm_joint_2']" in message
    assert "missing links ['link_2', 'end_effector']" in message
    assert "found joints" in message and "arm_joint_1" in message


def test_dangling_link_is_refused(tmp_path):
    """Removing only the joint leaves link_2 a second root; the names are checked before pinocchio parses."""
    path = write_variant(tmp_path, lambda root: root.remove(element(root, "joint", "arm_joint_2")))
    with pytest.raises(URDFError, match=r"missing joints \['arm_joint_2'\]"):
        load_robot(path)


def test_wrong_joint_axis_is_refused(tmp_path):
    """A wheel spinning about x is another kind of joint for pinocchio; the message names the allowed ones."""
    path = write_variant(
        tmp_path, lambda root: child(element(root, "joint", "wheel_left_joint"), "axis").set("xyz", "1 0 0")
    )
    with pytest.raises(URDFError, match=r"'wheel_left_joint' is JointModelRUBX, expected one of .*JointModelRUBY"):
        load_robot(path)


def test_asymmetric_wheels_are_refused(tmp_path):
    path = write_variant(
        tmp_path, lambda root: child(element(root, "joint", "wheel_left_joint"), "origin").set("xyz", "-0.116 0.2 0")
    )
    with pytest.raises(URDFError, match="symmetrically"):
        load_robot(path)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (None, "not found"),
        ("this is <not xml", "cannot read URDF"),
        (bytes(range(256)), "cannot read URDF"),
        ("<robot name='empty'/>", "missing joints"),
    ],
    ids=["missing", "garbage", "binary", "empty-robot"],
)
def test_unreadable_file_is_refused(tmp_path, content, match):
    path = tmp_path / "robot.urdf"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    with pytest.raises(URDFError, match=match):
        load_robot(path)


def test_directory_is_refused(tmp_path):
    with pytest.raises(URDFError, match="not found"):
        load_robot(tmp_path)
