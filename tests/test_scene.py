"""The scene's fast robot pose (JointFrames) against viser's own ViserUrdf.update_cfg."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
import viser
from viser.extras import ViserUrdf

from app.model.robot import RobotModel, load_robot
from app.ui.view.scene import RobotScene


@pytest.fixture(scope="module")
def server() -> Iterator[viser.ViserServer]:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield server
    finally:
        server.stop()


def test_joint_frames_match_viser_urdf(server: viser.ViserServer) -> None:
    robot: RobotModel = load_robot()
    scene = RobotScene(server, robot)
    reference = ViserUrdf(server, robot.urdf_path, root_node_name="/reference")
    assert scene.joints._joints is not None, "the fast path fell back to update_cfg"
    assert len(scene.joints._joints) == 7  # x, y, yaw, two wheels, two arm joints
    rng = np.random.default_rng(3)
    n = len(scene.urdf.get_actuated_joint_names())
    for cfg in [np.zeros(n), *rng.uniform(-3.0, 3.0, (6, n))]:
        scene.joints.update(cfg)
        reference.update_cfg(cfg)
        for mine, theirs in zip(scene.urdf._joint_frames, reference._joint_frames, strict=True):
            q_mine, q_theirs = np.asarray(mine.wxyz), np.asarray(theirs.wxyz)
            assert abs(float(q_mine @ q_theirs)) == pytest.approx(1.0, abs=1e-12)  # q and -q: one rotation
            assert np.allclose(mine.position, theirs.position, atol=1e-12)
