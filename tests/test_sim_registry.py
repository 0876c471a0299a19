"""State-API shapes for every registered robot (new robots are covered automatically)."""

from __future__ import annotations

import numpy as np
import pytest

from dexforge.assets.robots import ROBOTS
from dexforge.scene.config import ObjectConfig, SceneConfig
from dexforge.sim import BatchSim


@pytest.mark.parametrize("robot", ROBOTS.names())
def test_state_api_shapes(robot):
    info = ROBOTS.get(robot).info
    cube = ObjectConfig(name="cube", asset="primitive/box", size=[0.05, 0.05, 0.05], pos=(0.2, 0.0, 0.0))
    n = 3
    sim = BatchSim.from_scene(SceneConfig(robot={"name": robot}, objects=[cube]), n, nthread=2)
    J, F = len(info.joints), len(info.fingertip_sites)
    assert sim.action_dim == J  # mode "both": every joint is free
    sim.step(np.zeros((n, J)))
    shapes = {
        "robot_qpos": (n, J),
        "robot_qvel": (n, J),
        "robot_qpos_target": (n, J),
        "fingertip_pose": (n, F, 7),
        "fingertip_pos": (n, F, 3),
        "palm_pose": (n, 7),
        "palm_pos": (n, 3),
        "palm_quat": (n, 4),
        "time": (n,),
    }
    for name, shape in shapes.items():
        value = getattr(sim, name)
        assert value.shape == shape, name
        assert np.all(np.isfinite(value)), name
    assert sim.fingers == tuple(info.fingertip_sites)
    assert sim.object_pose("cube").shape == (n, 7)
    assert np.allclose(np.linalg.norm(sim.object_quat("cube"), axis=-1), 1.0)
    assert sim.object_linvel("cube").shape == (n, 3) and sim.object_angvel("cube").shape == (n, 3)
    assert sim.contact_forces("cube").shape == (n, 6)
    assert sim.contact_force_vectors("cube").shape == (n, 6, 3)
    assert sim.penetration("cube").shape == (n,)
    assert np.allclose(sim.time, sim.control_dt * 1)
    # robot joints inside their limits
    lo, hi = sim.robot_joint_limits.T
    assert np.all(sim.robot_qpos >= lo - 1e-2) and np.all(sim.robot_qpos <= hi + 1e-2)
