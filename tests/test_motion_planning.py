"""Motion-planning stages: target resolution, IK, OMPL planning around an obstacle, execution."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from _test_arm import registered_test_arm
from dexforge.assets.robots import ROBOTS
from dexforge.control.collision import CollisionChecker
from dexforge.control.motion_planning import (
    IKConfig,
    PlannerConfig,
    PlanningError,
    execute_plan,
    execute_plan_mujoco,
    palm_pose,
    plan_stage,
    plan_to_pose,
    plan_worlds,
    solve_ik,
    time_parameterize,
    try_plan_stage,
)
from dexforge.control.targets import resolve_target_pose
from dexforge.errors import ConfigError, DexforgeError
from dexforge.scene.builder import build_scene
from dexforge.scene.config import SceneConfig
from dexforge.utils.quat import quat_angle, quat_to_mat

pytest.importorskip("mink")
pytest.importorskip("ompl")

ARM_ROBOTS = ["_test_arm6"] + [r for r in ("ur10e_shadow", "franka_leap", "franka_gripper") if r in ROBOTS]


@pytest.fixture(scope="module", autouse=True)
def _test_arm():
    with registered_test_arm():
        yield


def _scene(robot: str, objects: list[dict]):
    return build_scene(SceneConfig(robot={"name": robot}, objects=objects))


# ---------------------------------------------------------------------------------------- target resolver


def test_resolve_target_pose_approaches():
    built = _scene("_test_arm6", [{"name": "apple", "asset": "everyday/apple", "pos": [0.1, 0.3, 0.0]}])
    data = built.make_data()
    obj = built.objects["apple"]
    pos, quat = resolve_target_pose(built, data, {"object": "apple", "offset": [0, 0, 0.12], "approach": "top"})
    origin = data.xpos[obj.body_id]
    assert pos[0] == pytest.approx(origin[0], abs=1e-6) and pos[1] == pytest.approx(origin[1], abs=1e-6)
    assert pos[2] > origin[2] + 0.12  # centre of the apple (above its bottom) plus the offset
    z = quat_to_mat(quat)[:, 2]
    np.testing.assert_allclose(z, [0, 0, -1], atol=1e-9)  # palm normal points down into the object
    base = data.xpos[built.robot.body_ids[0]]
    fwd = (origin - base) * [1, 1, 0]
    fwd /= np.linalg.norm(fwd)
    _, qf = resolve_target_pose(built, data, {"object": "apple", "approach": "front"})
    np.testing.assert_allclose(quat_to_mat(qf)[:, 2], fwd, atol=1e-9)
    _, qs = resolve_target_pose(built, data, {"object": "apple", "approach": "side"})
    zs = quat_to_mat(qs)[:, 2]
    assert abs(zs @ fwd) < 1e-9 and abs(zs[2]) < 1e-9 and zs[1] > 0  # object left of robot: palm faces +y
    po, _ = resolve_target_pose(built, data, {"object": "apple", "anchor": "origin"})
    np.testing.assert_allclose(po, origin)
    _, qy = resolve_target_pose(built, data, {"object": "apple", "approach": "top", "yaw": np.pi / 2})
    assert quat_angle(qy, quat) == pytest.approx(np.pi / 2, abs=1e-6)


def test_resolve_target_pose_errors_name_the_key():
    built = _scene("_test_arm6", [{"name": "apple", "asset": "everyday/apple", "pos": [0.1, 0.3, 0.0]}])
    data = built.make_data()
    with pytest.raises(ConfigError, match=r"target.object: unknown object 'pear'"):
        resolve_target_pose(built, data, {"object": "pear"})
    with pytest.raises(ConfigError, match=r"target.approach"):
        resolve_target_pose(built, data, {"object": "apple", "approach": "diagonal"})
    with pytest.raises(ConfigError, match=r"target.offset"):
        resolve_target_pose(built, data, {"object": "apple", "offset": [0, 0]})
    with pytest.raises(ConfigError, match=r"target.handle"):
        resolve_target_pose(built, data, {"object": "apple", "handle": True})


# ------------------------------------------------------------------------------------------------- IK


@pytest.mark.parametrize("robot", ARM_ROBOTS)
def test_ik_reaches_a_pose_the_arm_can_reach(robot):
    built = _scene(robot, [])
    data = built.make_data()
    arm = built.robot.group_index["arm"]
    # A pose produced by a known configuration is reachable by construction.
    q_known = data.qpos.copy()
    q_known[built.robot.qpos_adr[arm]] += np.linspace(0.2, -0.2, len(arm))
    probe = mujoco.MjData(built.model)
    probe.qpos[:] = q_known
    mujoco.mj_kinematics(built.model, probe)
    pos, quat = palm_pose(built, probe)
    hand = built.robot.qpos_adr[built.robot.group_index.get("hand", np.zeros(0, dtype=int))]
    res = solve_ik(built, pos, quat, data.qpos, config=IKConfig(pos_tol=2e-3, rot_tol=0.05))
    assert res.success, (res.pos_error, res.rot_error)
    assert res.pos_error < 2e-3 and res.rot_error < 0.05
    np.testing.assert_array_equal(res.qpos[hand], data.qpos[hand])  # hand joints held exactly
    lo, hi = built.robot.joint_range[arm].T
    assert np.all(res.q >= lo - 1e-6) and np.all(res.q <= hi + 1e-6)


def test_ik_failure_for_unreachable_target_names_it():
    built = _scene("_test_arm6", [{"name": "apple", "asset": "everyday/apple", "pos": [1.5, 0.0, 0.0]}])
    data = built.make_data()
    base = data.xpos[built.robot.body_ids[0]]
    target = {"object": "apple", "offset": [0, 0, 0.12], "approach": "top"}
    assert np.linalg.norm(data.xpos[built.objects["apple"].body_id] - base) == pytest.approx(2.0, abs=1e-6)
    with pytest.raises(PlanningError) as exc:
        plan_stage(built, data, target, ik_config=IKConfig(restarts=3))
    assert isinstance(exc.value, DexforgeError)
    assert exc.value.reason == "ik_failed"
    assert "apple" in str(exc.value) and "offset" in str(exc.value) and "out of reach" in str(exc.value)
    rec = try_plan_stage(built, data, target, ik_config=IKConfig(restarts=1))
    assert not rec.success and rec.reason == "ik_failed" and rec.plan is None
    assert rec.as_dict()["target"].startswith("target {object: apple")


# ------------------------------------------------------------------------------------------- planning


def _wall_scene():
    # Target above an apple to the robot's left; a fixed wall between the home palm pose and it.
    return _scene(
        "_test_arm6",
        [
            {"name": "apple", "asset": "everyday/apple", "pos": [0.1, 0.3, 0.0]},
            {"name": "wall", "asset": "primitive/box", "size": [0.5, 0.04, 0.45], "pos": [0.05, 0.1, 0.0],
             "fixed": True},
        ],
    )


def test_planner_reaches_target_around_obstacle():
    built = _wall_scene()
    data = built.make_data()
    arm = built.robot.group_index["arm"]
    target = {"object": "apple", "offset": [0, 0, 0.12], "approach": "top"}
    cfg = PlannerConfig(time_limit=5.0, seed=3)
    plan = plan_stage(built, data, target, config=cfg)
    checker = CollisionChecker(built, arm, data.qpos)
    start = data.qpos[built.robot.qpos_adr[arm]].copy()
    # The straight joint-space line collides with the wall, so a real plan was needed.
    assert not checker.path_valid(np.stack([start, plan.goal]), step=0.01)
    assert plan.planner == "RRTConnect"
    np.testing.assert_allclose(plan.waypoints[0], start, atol=1e-9)
    np.testing.assert_allclose(plan.waypoints[-1], plan.goal)
    assert plan.positions.shape[1] == len(arm) and plan.dt == pytest.approx(1 / 20)
    assert all(checker.is_valid(q) for q in plan.positions), "a trajectory state collides"
    assert checker.path_valid(plan.waypoints, step=0.01)
    speeds = np.abs(np.diff(np.concatenate([start[None], plan.positions]), axis=0)) / plan.dt
    assert speeds.max() <= cfg.max_joint_speed * 1.05
    result = execute_plan_mujoco(built, data, plan)
    assert result.pos_error < 0.02, result
    assert result.rot_error < 0.2
    # Nothing but the robot moved much: the wall is fixed and the apple untouched.
    np.testing.assert_allclose(data.xpos[built.objects["apple"].body_id][:2], [0.1, 0.3], atol=5e-3)


def test_plans_repeat_within_a_process():
    """OMPL is re-seeded per plan: a plan after other plans in the same process follows the same path."""
    built = _wall_scene()
    data = built.make_data()
    target = {"object": "apple", "offset": [0, 0, 0.12], "approach": "top"}
    cfg = PlannerConfig(time_limit=5.0, seed=5)
    first = plan_stage(built, data, target, config=cfg)
    plan_stage(built, data, target, config=PlannerConfig(time_limit=5.0, seed=11))  # consumes other numbers
    again = plan_stage(built, data, target, config=cfg)
    assert first.planner == again.planner == "RRTConnect"
    assert first.waypoints.shape == again.waypoints.shape
    np.testing.assert_allclose(first.waypoints, again.waypoints, atol=1e-9)
    np.testing.assert_allclose(first.positions, again.positions, atol=1e-9)


def test_plans_are_executable_for_every_seed():
    """Simplification counts rounds (no wall-clock budget) and keeps only paths whose time-sampled trajectory
    passes the fine collision check: every seed plans, twice identically, and its trajectory is free."""
    built = _wall_scene()
    data = built.make_data()
    arm = built.robot.group_index["arm"]
    checker = CollisionChecker(built, arm, data.qpos)
    target = {"object": "apple", "offset": [0, 0, 0.12], "approach": "top"}
    for seed in range(4):
        cfg = PlannerConfig(time_limit=5.0, seed=seed)
        plan = plan_stage(built, data, target, config=cfg)
        assert checker.path_valid(np.concatenate([plan.waypoints[:1], plan.positions]), cfg.check_step)
        again = plan_stage(built, data, target, config=cfg)
        np.testing.assert_array_equal(plan.waypoints, again.waypoints)


def test_no_plan_in_time_is_a_recorded_failure():
    built = _wall_scene()
    data = built.make_data()
    target = {"object": "apple", "offset": [0, 0, 0.12], "approach": "top"}
    rec = try_plan_stage(built, data, target, config=PlannerConfig(time_limit=0.0))
    assert not rec.success and rec.reason == "no_plan"
    assert "no collision-free path" in rec.message and "apple" in rec.message


def test_start_in_collision_raises():
    built = _scene("_test_arm6", [{"name": "block", "asset": "primitive/box", "size": [0.3, 0.3, 0.3],
                                   "pos": [0.04, 0.0, 0.3], "fixed": True}])
    data = built.make_data()
    with pytest.raises(PlanningError, match=r"start configuration is in collision \(.*block"):
        plan_to_pose(built, data, np.array([0.3, 0.0, 0.3]), np.array([0.0, 1.0, 0.0, 0.0]))


def test_direct_segment_when_free_and_ignore_objects():
    built = _scene("_test_arm6", [{"name": "apple", "asset": "everyday/apple", "pos": [0.1, 0.0, 0.0]}])
    data = built.make_data()
    plan = plan_stage(built, data, {"object": "apple", "offset": [0, 0, 0.15], "approach": "top"})
    assert plan.planner == "direct" and len(plan.waypoints) == 2
    # Reaching into the apple is a collision unless the apple is ignored (final approach).
    inside = {"object": "apple", "offset": [0, 0, 0.03], "approach": "top"}
    rec = try_plan_stage(built, data, inside, ik_config=IKConfig(restarts=2))
    assert not rec.success and rec.reason == "ik_failed" and "collides (" in rec.message and "apple" in rec.message
    ok = plan_stage(built, data, inside, ignore_objects=["apple"])
    assert ok.ik.pos_error < 5e-3


def test_time_parameterize_endpoints_and_speed():
    w = np.array([[0.0, 0.0], [1.0, 0.5], [1.0, -0.5]])
    pos = time_parameterize(w, dt=0.05, max_speed=1.0)
    np.testing.assert_allclose(pos[-1], w[-1])
    steps = np.abs(np.diff(np.concatenate([w[:1], pos]), axis=0)).max(axis=1) / 0.05
    assert steps.max() <= 1.0 + 1e-6 and steps.max() > 0.8
    assert steps[0] < 0.05 and steps[-1] < 0.05  # eases in and out
    assert len(pos) == int(np.ceil(1.875 * 2.0 / 1.0 / 0.05))


def test_plan_and_execute_on_batched_sim():
    from dexforge.sim import BatchSim

    built = _wall_scene()
    sim = BatchSim.from_scene(built, num_envs=2, nthread=1)
    sim.set_control_mode("hand")
    target = {"object": "apple", "offset": [0, 0, 0.12], "approach": "top"}
    records = plan_worlds(sim, target, env_ids=[1])
    assert len(records) == 1 and records[0].success, records[0].message
    q0 = sim.robot_qpos.copy()
    out = execute_plan(sim, records[0].plan, env_ids=[1])
    assert out["pos_error"].shape == (1,) and out["pos_error"][0] < 0.02, out
    assert sim.control.mode == "hand"  # restored
    arm = built.robot.group_index["arm"]
    np.testing.assert_allclose(sim.robot_qpos[0, arm], q0[0, arm], atol=2e-3)  # world 0 held still
    hand = built.robot.group_index["hand"]
    np.testing.assert_allclose(sim.robot_qpos[1, hand], q0[1, hand], atol=2e-3)  # hand held in world 1


# Per-robot obstacle layouts relative to the home palm position: apple dx, apple y, wall y, wall dx. The
# wall is as tall as the home palm height. (ur10e_shadow: 6/6 plans in 0.6-1.2 s on the 2-core CPU.)
_REAL_LAYOUTS = {"ur10e_shadow": (0.1, 0.3, 0.12, 0.0), "franka_leap": (0.15, 0.35, 0.2, 0.1),
                 "franka_gripper": (0.15, 0.35, 0.2, 0.1)}


@pytest.mark.parametrize("robot", [r for r in _REAL_LAYOUTS if r in ROBOTS])
def test_planner_around_obstacle_real_robots(robot):
    home = _scene(robot, [])
    p0, _ = palm_pose(home, home.make_data())
    dx, apple_y, wall_y, wall_dx = _REAL_LAYOUTS[robot]
    built = _scene(robot, [
        {"name": "apple", "asset": "everyday/apple", "pos": [float(p0[0]) + dx, apple_y, 0.0]},
        {"name": "wall", "asset": "primitive/box", "size": [0.5, 0.04, float(p0[2])],
         "pos": [float(p0[0]) + wall_dx, wall_y, 0.0], "fixed": True},
    ])
    data = built.make_data()
    arm = built.robot.group_index["arm"]
    plan = plan_stage(built, data, {"object": "apple", "offset": [0, 0, 0.15], "approach": "top"})
    checker = CollisionChecker(built, arm, data.qpos)
    start = data.qpos[built.robot.qpos_adr[arm]].copy()
    assert not checker.path_valid(np.stack([start, plan.goal]), step=0.01)
    assert all(checker.is_valid(q) for q in plan.positions)
    result = execute_plan_mujoco(built, data, plan)
    assert result.pos_error < 0.02, result
