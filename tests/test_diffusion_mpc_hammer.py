"""MPPI hammer demonstrator: the staged cost reads the env's own sites, MPPI lowers it against zero actions,
and a tiny collection gives a well-formed dataset."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")

from dexforge.diffusion import mpc_hammer as H  # noqa: E402
from dexforge.diffusion.envs import make_env, set_goal  # noqa: E402
from dexforge.errors import ConfigError  # noqa: E402


def _tiny(**mpc) -> H.HammerMPCConfig:
    base = H.default_hammer_config()
    kw = {"n_samples": 16, "horizon": 10, "n_knots": 3, "first_iterations": 1, "plan_substeps": 1, **mpc}
    return dataclasses.replace(base, mpc=dataclasses.replace(base.mpc, **kw))


def _env(seed: int):
    e = make_env("hammer", max_episode_steps=50)
    e.reset(seed=seed)
    set_goal("hammer", e, "full", np.random.default_rng([seed, 7]))
    return e


def test_cost_points_match_env_sites():
    e = _env(3)
    u = e.unwrapped
    cost = H.HammerCost(e, H.HammerCostConfig())
    p = cost.points(u.data.qpos[None, None].copy())  # each [1, 1, 3]
    np.testing.assert_allclose(p["palm"][0, 0], u.data.site_xpos[u.S_grasp_site_id], atol=1e-9)
    np.testing.assert_allclose(p["head"][0, 0], u.data.site_xpos[u.tool_site_id], atol=1e-9)
    np.testing.assert_allclose(p["nail"][0, 0], u.data.site_xpos[u.target_obj_site_id], atol=1e-9)
    t = cost.step_terms(u.data.qpos[None, None].copy(), u.data.qvel[None, None].copy())
    assert t["success"][0, 0] == 0.0  # the nail starts undriven
    assert t["nail"][0, 0] == pytest.approx(np.linalg.norm(u.data.site_xpos[u.target_obj_site_id]
                                                           - u.data.site_xpos[u.goal_site_id]))
    e.close()


def test_mppi_lowers_cost_versus_zero_actions():
    cfg = _tiny()
    e = _env(0)
    mpc = H.HammerMPPI(e, cfg, np.random.default_rng(0))
    zero = np.zeros((1, cfg.mpc.horizon, mpc.A))  # [1, H, A]
    qpos, qvel = mpc.sim.rollout(zero)
    c_zero = float(H.hammer_sequence_cost(mpc.cost, qpos, qvel, zero, mpc.prev)[0])
    mpc.plan = zero[0].copy()  # start MPPI from the zero sequence itself
    for _ in range(4):
        mpc.improve()
    assert np.isfinite(c_zero) and mpc.plan_cost() < c_zero
    e.close()


def test_tiny_collection_shapes():
    ds, stats = H.collect_hammer_demos(1, seed=0, keep_failures=True, config=_tiny(n_samples=8, horizon=4),
                                       episode_steps=5)
    assert ds.env == "hammer" and ds.states.shape == (1, 6, 46) and ds.actions.shape == (1, 5, 26)
    assert np.isfinite(ds.states).all() and np.isfinite(ds.actions).all()
    assert np.abs(ds.actions).max() <= 1.0 and ds.lengths.tolist() == [5]
    assert stats["attempts"] == 1 and stats["kept"] == 1 and len(stats["final_depths"]) == 1


def test_bad_arguments():
    with pytest.raises(ConfigError):
        H.collect_hammer_demos(0)
    with pytest.raises(ConfigError):
        H.collect_hammer_demos(1, goal_set="nope")
