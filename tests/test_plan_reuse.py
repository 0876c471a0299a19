"""Plan reuse across randomized worlds: a stored plan shifted onto a nearby start/goal is collision-checked in
the new world and reaches its target; far starts and colliding shifts are planned from scratch."""

from __future__ import annotations

import numpy as np
import pytest

from _test_arm import registered_test_arm
from dexforge.control.collision import CollisionChecker
from dexforge.control.motion_planning import PlannerConfig, execute_plan_mujoco
from dexforge.control.targets import resolve_target_pose
from dexforge.learn.plan_reuse import PlanLibrary, PlanReuseConfig, shift_path
from dexforge.scene.builder import build_scene
from dexforge.scene.config import SceneConfig

pytest.importorskip("mink")
pytest.importorskip("ompl")

TARGET = {"object": "apple", "offset": [0, 0, 0.12], "approach": "top"}


APPLE = {"name": "apple", "asset": "everyday/apple", "pos": [0.1, 0.3, 0.0]}
WALL = {"name": "wall", "asset": "primitive/box", "size": [0.5, 0.04, 0.45], "pos": [0.05, 0.1, 0.0], "fixed": True}


@pytest.fixture(scope="module")
def scenes():
    with registered_test_arm():
        yield (build_scene(SceneConfig(robot={"name": "_test_arm6"}, objects=[APPLE])),
               build_scene(SceneConfig(robot={"name": "_test_arm6"}, objects=[APPLE, WALL])))


def test_shift_path_moves_endpoints_and_keeps_shape():
    w = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])  # [3, 2]
    out = shift_path(w, np.array([0.1, 0.0]), np.array([1.0, 1.2]))
    np.testing.assert_allclose(out[0], [0.1, 0.0])
    np.testing.assert_allclose(out[-1], [1.0, 1.2])
    # the middle waypoint sits halfway along the path: half of each endpoint offset
    np.testing.assert_allclose(out[1], [1.0 + 0.05, 0.1])
    np.testing.assert_allclose(shift_path(w, w[0], w[-1]), w)


def test_library_reuses_a_shifted_plan_that_reaches_the_target(scenes):
    built = scenes[0]
    arm = built.robot.group_index["arm"]
    qadr = built.robot.qpos_adr[arm]
    cfg = PlannerConfig(seed=3)
    lib = PlanLibrary()
    d0 = built.make_data()
    pos, quat = resolve_target_pose(built, d0, TARGET)
    lib.plan(built, d0, pos, quat, config=cfg)
    assert lib.planned == 1 and lib.reused == 0

    d1 = built.make_data()  # a randomized world: start 0.03 rad off, target 1 cm off
    d1.qpos[qadr] += 0.03
    pos1 = pos + np.array([0.01, -0.005, 0.0])
    plan = lib.plan(built, d1, pos1, quat, config=cfg)
    assert plan.planner == "reused" and lib.reused == 1 and lib.planned == 1
    np.testing.assert_allclose(plan.waypoints[0], d1.qpos[qadr])
    checker = CollisionChecker(built, arm, d1.qpos)
    assert checker.path_valid(np.concatenate([d1.qpos[qadr][None], plan.positions]), step=0.02)
    speeds = np.abs(np.diff(plan.positions, axis=0)) / plan.dt
    assert speeds.max() <= cfg.max_joint_speed * 1.05
    res = execute_plan_mujoco(built, d1, plan)
    assert res.pos_error < 0.02, res  # the shifted plan ends at the new world's own target


def test_colliding_shift_is_rejected_and_planned_fresh(scenes):
    open_scene, wall_scene = scenes
    lib = PlanLibrary()
    d = open_scene.make_data()
    pos, quat = resolve_target_pose(open_scene, d, TARGET)
    lib.plan(open_scene, d, pos, quat, config=PlannerConfig(seed=3))  # the straight joint line, no wall
    # the same start and goal with a wall in the way: the stored straight line collides -> a fresh plan
    dw = wall_scene.make_data()
    plan = lib.plan(wall_scene, dw, pos, quat, config=PlannerConfig(seed=3))
    assert lib.rejected == 1 and lib.planned == 2 and plan.planner == "RRTConnect"
    arm = wall_scene.robot.group_index["arm"]
    q0 = dw.qpos[wall_scene.robot.qpos_adr[arm]]
    assert CollisionChecker(wall_scene, arm, dw.qpos).path_valid(np.concatenate([q0[None], plan.positions]), 0.02)


def test_far_goal_and_reuse_off_plan_fresh(scenes):
    built = scenes[0]
    d = built.make_data()
    pos, quat = resolve_target_pose(built, d, TARGET)
    strict = PlanLibrary(PlanReuseConfig(max_goal_delta=0.0))
    for _ in range(2):
        strict.plan(built, d, pos + np.array([0.02, 0.0, 0.0]) * strict.planned, quat, config=PlannerConfig(seed=3))
    assert strict.planned == 2 and strict.rejected == 1
    off = PlanLibrary(PlanReuseConfig(enabled=False))
    for _ in range(2):
        off.plan(built, d, pos, quat, config=PlannerConfig(seed=3))
    assert off.planned == 2 and off.reused == 0 and off.rejected == 0
