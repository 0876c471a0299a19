"""MPPI pen / block demonstrators: simulator rollouts match env.step, the planner lowers the task cost,
tiny collections give well-formed datasets, and half goal sets put goals in the right half."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")

from dexforge.diffusion import mpc_expert as M  # noqa: E402
from dexforge.diffusion.envs import make_env, set_goal  # noqa: E402
from dexforge.errors import ConfigError  # noqa: E402

TINY = {"n_samples": 8, "horizon": 4, "n_knots": 2, "first_iterations": 1, "episode_steps": 4, "plan_substeps": 1}


def _env(env: str, seed: int, goal_set: str = "full"):
    e = make_env(env, max_episode_steps=50)
    e.reset(seed=seed)
    set_goal(env, e, goal_set, np.random.default_rng([seed, 7]))
    return e


@pytest.mark.parametrize("env", ["pen", "block"])
def test_rollout_reproduces_env_step(env):
    e = _env(env, 5)
    sim = M.SimRollout(e, env)
    rng = np.random.default_rng(0)
    acts = np.clip(sim.current_action() + 0.3 * rng.standard_normal((1, 3, e.action_space.shape[0])), -1, 1)
    qpos, qvel = sim.rollout(acts)  # [1, 3, nq], [1, 3, nv]
    assert qpos.shape == (1, 3, e.unwrapped.model.nq) and qvel.shape == (1, 3, e.unwrapped.model.nv)
    for t in range(3):
        e.step(acts[0, t].astype(np.float32))
        np.testing.assert_allclose(e.unwrapped.data.qpos, qpos[0, t], atol=1e-6)
    e.close()


def test_pen_pose_matches_env_observation():
    e = _env("pen", 2)
    cost = M.PenCost(e, M.default_config("pen"))
    import mujoco

    u = e.unwrapped
    e.action_space.seed(0)
    for _ in range(15):
        obs, *_ = e.step(e.action_space.sample())
    d = mujoco.MjData(u.model)
    d.qpos[:] = u.data.qpos
    mujoco.mj_kinematics(u.model, d)  # the env's site-based pose at the current qpos
    pos, axis = cost.pose(u.data.qpos.copy())
    ref_axis = d.site_xpos[u.obj_t_site_id] - d.site_xpos[u.obj_b_site_id]
    np.testing.assert_allclose(axis, ref_axis / np.linalg.norm(ref_axis), atol=1e-9)
    np.testing.assert_allclose(pos, d.xpos[u.obj_body_id], atol=1e-9)
    assert np.linalg.norm(axis - obs[33:36]) < 0.05  # obs lags by one physics substep
    np.testing.assert_allclose(cost.goal_axis, obs[36:39], atol=1e-9)  # the env's desired orientation
    e.close()


@pytest.mark.parametrize("env", ["pen", "block"])
def test_mppi_lowers_task_cost_versus_zero_actions(env):
    cfg = dataclasses.replace(M.default_config(env), n_samples=24, horizon=8, n_knots=3, plan_substeps=1)
    e = _env(env, 13)
    mpc = M.MPPI(e, env, cfg, np.random.default_rng(0))
    zero = np.zeros((1, cfg.horizon, mpc.A))  # [1, H, A]

    def cost_of(plan):
        qp, qv = mpc.sim.rollout(plan)
        return float(M.sequence_cost(mpc.cost, qp, qv, plan, mpc.prev, cfg)[0])

    c_zero, c_start = cost_of(zero), cost_of(mpc.plan[None])
    for _ in range(8):
        mpc.improve()
    c_plan = cost_of(mpc.plan[None])
    assert c_plan < c_zero
    assert c_plan < c_start
    assert np.all(np.abs(mpc.plan) <= 1.0)
    e.close()


@pytest.mark.parametrize("env", ["pen", "block"])
def test_tiny_collection_shapes(env):
    cfg = dataclasses.replace(M.default_config(env), **TINY)
    fn = M.collect_pen_demos if env == "pen" else M.collect_block_demos
    ds, stats = fn(2, seed=1, keep_failures=True, config=cfg)
    S = 45 if env == "pen" else 61
    A = 24 if env == "pen" else 20
    assert ds.env == env and ds.source == "mppi"
    assert ds.states.shape == (2, 5, S) and ds.actions.shape == (2, 4, A)
    assert list(ds.lengths) == [4, 4] and ds.success.shape == (2,)
    assert np.all(np.isfinite(ds.states)) and np.all(np.isfinite(ds.actions))
    assert np.all(np.abs(ds.actions) <= 1.0)
    assert stats["attempts"] == stats["kept"] == 2 and 0.0 <= stats["success_rate"] <= 1.0
    assert stats["seconds_per_episode"] > 0 and stats["cpu_seconds_per_episode"] > 0


def test_train_half_goals_lie_in_the_training_half():
    cfg = dataclasses.replace(M.default_config("pen"), **{**TINY, "episode_steps": 1})
    ds, stats = M.collect_pen_demos(3, seed=4, goal_set="train-half", keep_failures=True, config=cfg)
    goal_axis = ds.states[:, 0, 36:39]  # [N, 3] the env's desired orientation
    assert np.all(goal_axis[:, 0] > 0)  # right hemisphere
    np.testing.assert_allclose(goal_axis, np.asarray(stats["goals"]), atol=1e-6)
    cfg = dataclasses.replace(M.default_config("block"), **{**TINY, "episode_steps": 1})
    _, stats = M.collect_block_demos(3, seed=4, goal_set="train-half", keep_failures=True, config=cfg)
    yaws = np.asarray(stats["goals"])[:, 0]
    assert np.all((yaws > 0) & (yaws < np.pi))


def test_bad_arguments_raise_config_errors():
    with pytest.raises(ConfigError):
        M.default_config("door")
    with pytest.raises(ConfigError):
        M.collect_pen_demos(0)
    with pytest.raises(ConfigError):
        M.collect_block_demos(1, goal_set="left")
    with pytest.raises(ConfigError):
        M.MPCConfig(n_samples=1)
    with pytest.raises(ConfigError):
        M.MPCConfig(sigma=0.0)
