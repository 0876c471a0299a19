"""BatchSim: determinism, subset reset, freeze modes, contact forces, randomization, torch views, IK."""

from __future__ import annotations

import numpy as np
import pytest

from dexforge.assets.robots import ROBOTS
from dexforge.errors import ConfigError
from dexforge.scene.config import ObjectConfig, RandomizationConfig, SceneConfig
from dexforge.sim import BatchSim, ControlSpec
from dexforge.sim.control import MODE_GROUPS, free_joints

CUBE = ObjectConfig(name="cube", asset="primitive/box", size=[0.05, 0.05, 0.05], pos=(0.25, 0.25, 0.0))


def _robot(preferred: str) -> str:
    names = ROBOTS.names()
    if not names:
        pytest.skip("no robots registered")
    return preferred if preferred in names else names[0]


def _scene(robot: str, objects=(CUBE,), **kw) -> SceneConfig:
    return SceneConfig(robot={"name": robot}, objects=list(objects), **kw)


def _run(sim: BatchSim, steps: int, seed: int = 1) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        sim.step(rng.uniform(-1, 1, (sim.num_envs, sim.action_dim)))


RAND = RandomizationConfig(
    object_pos=0.02,
    object_yaw=0.3,
    friction={"low": 0.5, "high": 1.5},
    mass={"low": 0.8, "high": 1.2},
    com=0.005,
    robot_qpos=0.02,
)


def test_determinism_same_seed_and_thread_independence():
    cfg = _scene(_robot("leap"), randomization=RAND)
    a = BatchSim.from_scene(cfg, 4, seed=7, nthread=2)
    b = BatchSim.from_scene(cfg, 4, seed=7, nthread=2)
    c = BatchSim.from_scene(cfg, 4, seed=7, nthread=1)
    shared = BatchSim.from_scene(cfg, 4, seed=7, nthread=2, persistent=False)
    for s in (a, b, c, shared):
        _run(s, 15)
    assert np.array_equal(a.get_state(), b.get_state())
    assert np.array_equal(a.get_state(), c.get_state())
    assert np.array_equal(a.get_state(), shared.get_state())
    assert np.array_equal(a.fingertip_pose, shared.fingertip_pose)
    d = BatchSim.from_scene(cfg, 4, seed=8, nthread=2)
    _run(d, 15)
    assert not np.array_equal(a.get_state(), d.get_state())
    # reseeding through reset reproduces the first episode
    a.reset(seed=7)
    _run(a, 15)
    assert np.array_equal(a.get_state(), b.get_state())


def test_per_world_seeds_are_independent():
    cfg = _scene(_robot("leap"), randomization=RandomizationConfig(object_pos=0.03, robot_qpos=0.02))
    a = BatchSim.from_scene(cfg, 2, nthread=1)
    b = BatchSim.from_scene(cfg, 2, nthread=1)
    a.reset(seed=[11, 12])
    b.reset(seed=[11, 99])
    sa, sb = a.get_state(), b.get_state()
    assert np.array_equal(sa[0], sb[0]) and not np.array_equal(sa[1], sb[1])
    with pytest.raises(ValueError, match="one seed per world"):
        a.reset(seed=[1, 2, 3])


def test_reset_subset_leaves_other_worlds_untouched():
    cfg = _scene(_robot("leap"), randomization=RandomizationConfig(object_pos=0.02, robot_qpos=0.01))
    a = BatchSim.from_scene(cfg, 4, seed=3, nthread=2)
    b = BatchSim.from_scene(cfg, 4, seed=3, nthread=2)
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    for _ in range(8):
        a.step(rng_a.uniform(-1, 1, (4, a.action_dim)))
        b.step(rng_b.uniform(-1, 1, (4, b.action_dim)))
    before = a.get_state()
    a.reset([1, 3])
    after = a.get_state()
    assert np.array_equal(after[[0, 2]], before[[0, 2]])
    assert not np.array_equal(after[[1, 3]], before[[1, 3]])
    assert np.all(a.episode_step[[1, 3]] == 0) and np.all(a.episode_step[[0, 2]] == 8)
    assert np.all(a.time[[1, 3]] == 0.0)
    for _ in range(8):
        a.step(rng_a.uniform(-1, 1, (4, a.action_dim)))
        b.step(rng_b.uniform(-1, 1, (4, b.action_dim)))
    # untouched worlds continue exactly as in a batch that never reset
    assert np.array_equal(a.get_state()[[0, 2]], b.get_state()[[0, 2]])
    with pytest.raises(ValueError):
        a.reset([4])


@pytest.mark.parametrize("mode", list(MODE_GROUPS))
def test_freeze_modes_hold_frozen_joints(mode):
    robot = _robot("franka_leap")
    sim = BatchSim.from_scene(_scene(robot, objects=()), 2, nthread=2)
    try:
        sim.set_control_mode(mode)
    except ConfigError as exc:
        assert "lacks" in str(exc)
        pytest.skip(f"{robot} has no joints for {mode}")
    free = sim.free_joint_ids
    frozen = np.setdiff1d(np.arange(sim.layout.num_joints), free)
    assert sim.action_dim == len(free)
    q0 = sim.robot_qpos
    _run(sim, 100)
    q = sim.robot_qpos
    if len(frozen):
        assert np.abs(q[:, frozen] - q0[:, frozen]).max() < 1e-3
    assert np.abs(q[:, free] - q0[:, free]).max() > 1e-2  # the free joints did move


def test_free_joints_union_and_unknown_mode():
    sim = BatchSim.adroit_door(1, nthread=1)
    lay = sim.layout
    got = free_joints(lay, "arm_two_finger")
    want = np.unique(np.concatenate([lay.groups["arm"], lay.groups["thumb"], lay.groups["middle"]]))
    assert np.array_equal(got, want)
    assert len(free_joints(lay, "both")) == lay.num_joints
    with pytest.raises(ConfigError, match="unknown control mode"):
        free_joints(lay, "fingers")


def test_contact_force_when_pressing_and_zero_when_apart():
    robot = _robot("leap")
    probe = BatchSim.from_scene(_scene(robot, objects=()), 1, nthread=1)
    ff = probe.fingers.index("index")
    tip = probe.fingertip_pos[0, ff]
    box = ObjectConfig(
        name="block", asset="primitive/box", size=[0.02, 0.02, 0.02], pos=(tip[0], tip[1], tip[2] - 0.01), fixed=True
    )
    pressing = BatchSim.from_scene(_scene(robot, objects=(box,)), 2, nthread=2)
    for _ in range(10):
        pressing.step()
    f = pressing.contact_forces("block")  # [N, 6]
    assert f.shape == (2, 6)
    assert np.all(f[:, 1] > 1e-3)  # index finger group
    assert np.all(pressing.penetration("block") > 0)
    # matches forces summed from MuJoCo's contact list (settled press: one substep apart)
    assert np.allclose(f[0], _group_forces_from_contacts(pressing, "block"), rtol=0.05, atol=1e-3)
    far = box.model_copy(update={"pos": (0.6, 0.4, 0.0)})
    apart = BatchSim.from_scene(_scene(robot, objects=(far,)), 2, nthread=2)
    apart.step()
    assert np.all(apart.contact_forces("block") == 0.0)
    assert np.all(apart.penetration() == 0.0)


def _group_forces_from_contacts(sim: BatchSim, name: str) -> np.ndarray:
    import mujoco

    d, m = sim.world_data(0), sim.model
    obj = set(sim.layout.objects[name].geom_ids.tolist())
    groups = [set(sim.scene.robot.contact_geoms[g].tolist()) for g in ("th", "ff", "mf", "rf", "lf", "palm")]
    f = np.zeros((6, 3))
    for i in range(d.ncon):
        c = d.contact[i]
        for k, gs in enumerate(groups):
            if (c.geom1 in gs and c.geom2 in obj) or (c.geom2 in gs and c.geom1 in obj):
                fc = np.zeros(6)
                mujoco.mj_contactForce(m, d, i, fc)
                f[k] += c.frame.reshape(3, 3).T @ fc[:3]
    return np.linalg.norm(f, axis=-1)


def test_delta_and_absolute_targets_are_clipped():
    sim = BatchSim.adroit_door(2, nthread=1, control=ControlSpec(action_type="absolute"))
    lo, hi = sim.layout.joint_range.T
    sim.apply_action(np.ones((2, sim.action_dim)))
    assert np.allclose(sim.robot_qpos_target, hi)
    sim.apply_action(-np.ones((2, sim.action_dim)))
    assert np.allclose(sim.robot_qpos_target, lo)
    d = BatchSim.adroit_door(1, nthread=1, control=ControlSpec(action_type="delta", delta_scale=0.05))
    t0 = d.robot_qpos_target
    d.apply_action(np.full((1, d.action_dim), 0.5))
    assert np.allclose(d.robot_qpos_target, np.clip(t0 + 0.025, lo, hi))
    with pytest.raises(ValueError, match="shape"):
        d.apply_action(np.zeros((1, d.action_dim + 1)))


def test_randomization_per_world_values_in_range():
    cfg = _scene(
        _robot("leap"),
        randomization=RandomizationConfig(
            object_pos=0.03, friction={"low": 0.5, "high": 1.5}, mass={"low": 0.5, "high": 2.0}, scale={"low": 0.8, "high": 1.2}
        ),
    )
    sim = BatchSim.from_scene(cfg, 6, seed=0, nthread=2)
    base = sim.scene.model
    g = sim.layout.objects["cube"].geom_ids[0]
    b = sim.layout.objects["cube"].body_id
    fr = sim.batch.expanded("geom_friction")[:, g, 0] / base.geom_friction[g, 0]
    assert np.all((fr >= 0.5) & (fr <= 1.5)) and np.unique(fr).size == 6
    size = sim.batch.expanded("geom_size")[:, g, 0] / base.geom_size[g, 0]
    assert np.all((size >= 0.8) & (size <= 1.2))
    mass = sim.batch.expanded("body_mass")[:, b] / base.body_mass[b]
    assert np.all((mass >= 0.5 * 0.8**3 - 1e-9) & (mass <= 2.0 * 1.2**3 + 1e-9))
    xy = sim.object_pos("cube")[:, :2] - np.array(CUBE.pos[:2])
    assert np.all(np.abs(xy) <= 0.03 + 1e-9) and np.abs(xy).max() > 0


def test_state_api_values_and_torch_zero_copy():
    import torch

    sim = BatchSim.adroit_door(3, nthread=2)
    _run(sim, 3)
    d = sim.world_data(1)
    assert np.allclose(sim.fingertip_pos[1], d.site_xpos[sim.layout.fingertip_site_ids])
    assert np.allclose(np.linalg.norm(sim.fingertip_pose[..., 3:], axis=-1), 1.0)
    assert np.allclose(sim.palm_pos[1], d.site_xpos[sim.layout.palm_site_id])
    assert np.allclose(sim.handle_pos("door")[1], d.xpos[sim.layout.objects["door"].joints["hinge"].handle_body_id])
    assert sim.joint_qpos("door", "hinge").shape == (3,)
    assert np.array_equal(sim.joint_limits("door", "latch"), sim.model.jnt_range[sim.model.joint("latch").id])
    t = sim.torch.robot_qpos
    assert isinstance(t, torch.Tensor) and t.shape == (3, sim.layout.num_joints)
    assert np.shares_memory(t.numpy(), sim.robot_qpos)  # cached array, no copy
    assert isinstance(sim.torch.contact_forces("door"), torch.Tensor)
    with pytest.raises(ConfigError, match="no object 'apple'"):
        sim.object_pose("apple")


def test_ee_delta_ik_moves_palm_in_commanded_direction():
    pytest.importorskip("mink")
    robot = _robot("franka_leap")
    sim = BatchSim.from_scene(_scene(robot, objects=()), 1, nthread=1, control=ControlSpec(action_type="ee_delta"))
    if sim.layout.floating:
        pytest.skip("needs an arm robot")
    p0 = sim.ee_pose[:, :3].copy()
    a = np.zeros((1, sim.action_dim))
    a[:, 0] = 1.0
    for _ in range(6):
        sim.step(a)
    dp = sim.ee_pose[0, :3] - p0[0]
    assert dp[0] > 0.02 and abs(dp[0]) > 2 * np.abs(dp[1:]).max()
