"""Trajectory recording, collection until N successes, and Minari export/load."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from _test_arm import registered_test_arm
from dexforge.learn.datasets import (
    BatchSimSource,
    DatasetError,
    EpisodeRecorder,
    collect,
    export_minari,
    mj_full_state,
    mj_restore_state,
)

minari = pytest.importorskip("minari")
pytest.importorskip("h5py")


@pytest.fixture
def minari_root(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    return tmp_path / "minari"


def _synthetic(num_envs=3, steps=40, seed=0):
    """Worlds whose 'state' is a counter; world w succeeds at step 5 + 2w unless its episode is odd."""
    rng = np.random.default_rng(seed)
    rec = EpisodeRecorder(num_envs)
    t = np.zeros(num_envs, dtype=int)
    ep_idx = np.zeros(num_envs, dtype=int)
    state = lambda: np.stack([t, ep_idx], axis=1).astype(float)  # noqa: E731 [N, 2]
    obs = lambda: np.stack([t, t * 2], axis=1).astype(np.float32)  # noqa: E731 [N, 2]
    rec.begin(np.arange(num_envs), obs(), state())
    for _ in range(steps):
        a = rng.uniform(-1, 1, (num_envs, 1)).astype(np.float32)
        t += 1
        horizon = 5 + 2 * np.arange(num_envs)
        end = t >= horizon
        success = end & (ep_idx % 2 == 0)
        trunc = end & ~success
        rec.step(a, obs(), -np.abs(a[:, 0]), success, trunc, state(), success)
        done = np.flatnonzero(end)
        t[done] = 0
        ep_idx[done] += 1
        if len(done):
            rec.begin(done, obs()[done], state()[done])
    return rec


def test_recorder_keeps_only_successful_episodes():
    rec = _synthetic()
    assert rec.n_success > 0 and rec.n_failed > 0
    assert len(rec.episodes) == rec.n_success
    assert rec.env_steps == 3 * 40
    for ep in rec.episodes:
        assert ep.success and ep.terminations[-1] and not ep.truncations.any()
        assert ep.length == 5 + 2 * ep.env_id
        assert ep.observations.shape == (ep.length + 1, 2) and ep.actions.shape == (ep.length, 1)
        np.testing.assert_array_equal(ep.infos["state"][:, 0], np.arange(ep.length + 1))
        assert ep.infos["success"].shape == (ep.length + 1,) and ep.infos["success"].sum() == 1


def test_recorder_requires_begin():
    rec = EpisodeRecorder(2)
    rec.begin([0], np.zeros((1, 2)), np.zeros((1, 3)))
    with pytest.raises(RuntimeError, match="world 1 stepped without begin"):
        rec.step(np.zeros((2, 1)), np.zeros((2, 2)), np.zeros(2), [False] * 2, [False] * 2, np.zeros((2, 3)),
                 [False] * 2)


def test_export_synthetic_dataset_loads(minari_root):
    rec = _synthetic()
    obs_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)
    act_space = gym.spaces.Box(-1, 1, (1,), np.float32)
    ds = export_minari("dexforge/synthetic/counter-v0", rec.episodes, observation_space=obs_space,
                       action_space=act_space, task="counter", env_steps=rec.env_steps)
    assert ds.total_episodes == len(rec.episodes)
    loaded = minari.load_dataset("dexforge/synthetic/counter-v0")
    assert loaded.total_episodes == len(rec.episodes)
    assert loaded.total_steps == sum(e.length for e in rec.episodes)
    meta = loaded.storage.metadata
    assert meta["dexforge_env_steps"] == 120 and meta["dexforge_success_count"] == len(rec.episodes)
    assert meta["dexforge_task"] == "counter" and meta["algorithm_name"] == "dexforge"
    for ep, orig in zip(loaded.iterate_episodes(), rec.episodes, strict=True):
        assert ep.terminations[-1] and ep.infos["success"][-1]
        np.testing.assert_allclose(ep.observations, orig.observations)
        np.testing.assert_allclose(ep.infos["state"], orig.infos["state"])
        np.testing.assert_allclose(ep.actions, orig.actions)
    # no temp directories left behind, and the id cannot be overwritten
    assert not [p for p in minari_root.iterdir() if p.name.startswith(".dexforge-tmp-")]
    with pytest.raises(DatasetError, match="already exists"):
        export_minari("dexforge/synthetic/counter-v0", rec.episodes, observation_space=obs_space,
                      action_space=act_space)
    with pytest.raises(DatasetError, match="no episodes"):
        export_minari("dexforge/synthetic/empty-v0", [], observation_space=obs_space, action_space=act_space)
    assert not (minari_root / "dexforge/synthetic/empty-v0").exists()


def test_failed_export_leaves_no_dataset(minari_root):
    rec = _synthetic()
    bad = rec.episodes[0]
    bad.infos["state"] = bad.infos["state"][:-1]  # inconsistent: T entries instead of T + 1
    with pytest.raises(DatasetError, match="T \\+ 1"):
        export_minari("dexforge/synthetic/broken-v0", rec.episodes, observation_space=gym.spaces.Box(-1, 1, (2,)),
                      action_space=gym.spaces.Box(-1, 1, (1,)))
    assert not (minari_root / "dexforge/synthetic/broken-v0").exists()
    assert not [p for p in minari_root.iterdir() if p.name.startswith(".dexforge-tmp-")]


def test_full_physics_state_restores_mjdata():
    with registered_test_arm() as rid:
        from dexforge.scene.builder import build_scene
        from dexforge.scene.config import SceneConfig

        built = build_scene(SceneConfig(robot={"name": rid}, objects=[{"name": "apple", "asset": "everyday/apple",
                                                                      "pos": [0.1, 0.2, 0.05]}]))
    d = built.make_data()
    d.ctrl[built.robot.actuator_ids[:6]] += 0.3
    mujoco.mj_step(built.model, d, nstep=30)
    s = mj_full_state(built.model, d)
    mujoco.mj_forward(built.model, d)  # after mj_step, xpos lags qpos by one integration
    pos = d.xpos.copy()
    mujoco.mj_step(built.model, d, nstep=30)
    assert not np.allclose(d.xpos, pos)
    mj_restore_state(built.model, d, s)
    np.testing.assert_allclose(d.xpos, pos)


def test_collect_rollout_on_real_scene_and_restore(minari_root):
    """Rollouts on a BatchSim: success = palm within 4 cm of a goal; noise makes some episodes fail."""
    from dexforge.scene.builder import build_scene
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim
    from dexforge.sim.gym_env import observe

    with registered_test_arm() as rid:
        cfg = SceneConfig(robot={"name": rid}, objects=[{"name": "apple", "asset": "everyday/apple",
                                                         "pos": [0.1, 0.2, 0.0]}])
        built = build_scene(cfg)
    sim = BatchSim.from_scene(built, num_envs=4, nthread=1)
    sim.set_control_mode("arm")
    goal = sim.palm_pos[0] + np.array([0.0, 0.0, -0.15])

    def evaluate(s):
        return {"success": np.linalg.norm(s.palm_pos - goal, axis=1) < 0.04, "fail": np.zeros(s.num_envs, bool)}

    src = BatchSimSource(sim, evaluate_fn=evaluate, episode_steps=12)
    rng = np.random.default_rng(0)
    j3 = list(built.robot.group_index["arm"]).index(2)

    def policy(obs):
        a = rng.normal(0.0, 0.4, (sim.num_envs, sim.action_dim))
        a[:, j3] += 0.25  # bending the elbow lowers the palm
        return np.clip(a, -1, 1)

    res = collect(src, policy, n_success=3, max_env_steps=2000, seed=1)
    assert res.complete and len(res.episodes) == 3
    assert res.n_failed > 0  # some episodes were truncated; they count in env_steps but are not kept
    assert res.env_steps > res.success_steps
    assert res.env_steps >= res.success_steps and res.env_steps > 0
    ds = export_minari("dexforge/test/reach-v0", res.episodes, observation_space=src.observation_space,
                       action_space=src.action_space, task="reach", env_steps=res.env_steps,
                       extra_metadata={"n_failed": res.n_failed})
    loaded = minari.load_dataset("dexforge/test/reach-v0")
    assert loaded.total_episodes == 3 and loaded.storage.metadata["dexforge_env_steps"] == res.env_steps
    assert loaded.storage.metadata["dexforge_n_failed"] == res.n_failed
    del ds
    for ep in loaded.iterate_episodes():
        assert ep.terminations[-1] and ep.infos["success"][-1] and not ep.infos["success"][:-1].any()
        assert ep.observations.shape == (len(ep.actions) + 1, src.observation_space.shape[0])
        states = ep.infos["state"]
        assert states.shape == (len(ep.actions) + 1, sim.get_state().shape[1])
        for k in (0, len(ep.actions)):  # reset state and final state restore the simulator
            sim.set_state(states[k][None], ids=[0])
            np.testing.assert_allclose(observe(sim)[0], ep.observations[k], rtol=1e-5, atol=1e-5)
