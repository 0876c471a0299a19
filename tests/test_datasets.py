"""Episode records and Minari export/load (the chain collection path is tested in test_policy.py)."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from _test_arm import registered_test_arm
from dexforge.learn.datasets import (
    DatasetError,
    EpisodeRecord,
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


class _Synthetic:
    """Three successful episodes whose 'state' is a step counter (episode w: 5 + 2w steps), 120 env steps."""

    def __init__(self, num_envs=3, seed=0):
        rng = np.random.default_rng(seed)
        self.env_steps = 120
        self.episodes = []
        for w in range(num_envs):
            n = 5 + 2 * w
            t = np.arange(n + 1)
            success = np.zeros(n + 1, dtype=bool)
            success[-1] = True
            term = np.zeros(n, dtype=bool)
            term[-1] = True
            self.episodes.append(EpisodeRecord(
                observations=np.stack([t, 2 * t], 1).astype(np.float32),  # [T+1, 2]
                actions=rng.uniform(-1, 1, (n, 1)).astype(np.float32), rewards=-rng.uniform(0, 1, n),
                terminations=term, truncations=np.zeros(n, dtype=bool),
                infos={"state": np.stack([t, np.full(n + 1, w)], 1).astype(float), "success": success},
                env_id=w, seed=None))


def _synthetic():
    return _Synthetic()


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
