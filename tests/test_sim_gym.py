"""Gymnasium front-ends: env checker, vector env shapes, same-step autoreset."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import dexforge.sim.gym_env  # noqa: F401  (registers dexforge/* ids)
from dexforge.assets.robots import ROBOTS
from dexforge.scene.config import ObjectConfig, SceneConfig
from dexforge.sim import BatchSim
from dexforge.sim.gym_env import DexforgeVectorEnv


def _check(env):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unbounded Box observation warnings
        check_env(env.unwrapped, skip_render_check=True)


def test_door_env_passes_env_checker():
    env = gym.make("dexforge/AdroitDoor-v0")
    _check(env)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_scene_env_passes_env_checker():
    if not ROBOTS.names():
        pytest.skip("no robots registered")
    robot = "leap" if "leap" in ROBOTS else ROBOTS.names()[0]
    cfg = SceneConfig(robot={"name": robot}, objects=[ObjectConfig(name="cube", asset="primitive/box", pos=(0.2, 0, 0))])
    env = gym.make("dexforge/Scene-v0", scene=cfg, nthread=1)
    _check(env)


def test_vector_env_steps_and_autoresets():
    calls = []

    def reward(sim, action):
        calls.append(action.shape)
        return -np.linalg.norm(sim.palm_pos - sim.handle_pos("door"), axis=-1), {"dist": np.zeros(sim.num_envs)}

    venv = DexforgeVectorEnv(BatchSim.adroit_door(3, nthread=2), episode_steps=4, reward_fn=reward)
    assert isinstance(venv, gym.vector.VectorEnv)
    obs, _ = venv.reset(seed=1)
    assert obs.shape == (3, venv.single_observation_space.shape[0]) and obs.dtype == np.float32
    for _ in range(4):
        obs, rew, term, trunc, info = venv.step(venv.action_space.sample())
        assert rew.shape == (3,) and np.all(rew < 0)
    assert np.all(trunc) and not np.any(term)
    assert "final_obs" in info and np.all(info["_final_obs"])
    assert np.all(venv.sim.episode_step == 0)  # reset in the same step
    assert calls == [(3, venv.single_action_space.shape[0])] * 4


def test_make_vec_entry_point():
    venv = gym.make_vec("dexforge/AdroitDoor-v0", num_envs=2, vectorization_mode="vector_entry_point", nthread=1)
    obs, _ = venv.reset(seed=0)
    assert obs.shape[0] == 2
    obs, *_ = venv.step(np.zeros((2, venv.single_action_space.shape[0]), dtype=np.float32))
    assert venv.observation_space.contains(obs)
