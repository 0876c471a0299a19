"""Gymnasium front-ends: a ``VectorEnv`` over a :class:`BatchSim` and a single ``Env`` (one world).

Observation (float32, flat): robot qpos, robot qvel, fingertip positions, palm pose, then per object its
pose, linear and angular velocity and internal joint positions, then ``obs_extra(sim)`` entries. Reward and
termination come from callables (model-written code in later stages); by default reward 0 and no
termination, with truncation at ``episode_steps``. Worlds that finish are reset in the same step
(``AutoresetMode.SAME_STEP``): the returned observation is the reset one and ``info["final_obs"]`` holds the
last observation of the finished episode.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from dexforge.sim.batch import BatchSim

RewardFn = Callable[[BatchSim, np.ndarray], Any]
"""``compute_dense_reward(sim, action) -> (total [N], terms dict)`` or just total [N]."""
EvaluateFn = Callable[[BatchSim], dict]
"""``evaluate(sim) -> {"success": bool[N], "fail": bool[N]}``."""
ObsExtraFn = Callable[[BatchSim], dict]
"""``obs_extra(sim) -> {name: [N, D]}``."""


def observe(sim: BatchSim, obs_extra: ObsExtraFn | None = None) -> np.ndarray:
    """The flat float32 observation [N, D] described in the module docstring."""
    n = sim.num_envs
    parts = [sim.robot_qpos, sim.robot_qvel, sim.fingertip_pos.reshape(n, -1), sim.palm_pose]
    for name in sim.object_names:
        parts += [sim.object_pose(name), sim.object_linvel(name), sim.object_angvel(name)]
        parts += [sim.joint_qpos(name, j)[:, None] for j in sim.joint_names(name)]
    if obs_extra is not None:
        for _, v in sorted(obs_extra(sim).items()):
            parts.append(np.asarray(v, dtype=float).reshape(n, -1))
    return np.concatenate(parts, axis=-1).astype(np.float32)


class DexforgeVectorEnv(VectorEnv):
    """``gymnasium.vector.VectorEnv`` over the N worlds of a :class:`BatchSim`."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        sim: BatchSim,
        *,
        episode_steps: int | None = None,
        reward_fn: RewardFn | None = None,
        evaluate_fn: EvaluateFn | None = None,
        obs_extra_fn: ObsExtraFn | None = None,
    ):
        self.sim = sim
        self.num_envs = sim.num_envs
        cfg = getattr(getattr(sim, "scene", None), "config", None)
        self.episode_steps = int(episode_steps or (cfg.sim.episode_steps if cfg is not None else 200))
        self.reward_fn, self.evaluate_fn, self.obs_extra_fn = reward_fn, evaluate_fn, obs_extra_fn
        dim = observe(sim, obs_extra_fn).shape[1]
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float32)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (sim.action_dim,), np.float32)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        ids = None if options is None else options.get("reset_mask")
        if seed is not None:
            first = seed if isinstance(seed, int) else int(seed[0])
            self.single_action_space.seed(first)
            self.action_space.seed(first)
        self.sim.reset(ids, seed=seed)
        return observe(self.sim, self.obs_extra_fn), {}

    def _outcome(self, a: np.ndarray):
        """Reward [N], terminated [N], truncated [N] and info after a step with actions ``a``."""
        reward = np.zeros(self.num_envs)
        info: dict[str, Any] = {}
        if self.reward_fn is not None:
            out = self.reward_fn(self.sim, a)
            total, terms = out if isinstance(out, tuple) else (out, {})
            reward = np.asarray(total, dtype=float).reshape(self.num_envs)
            info.update({f"reward/{k}": np.asarray(v) for k, v in terms.items()})
        terminated = np.zeros(self.num_envs, dtype=bool)
        if self.evaluate_fn is not None:
            ev = self.evaluate_fn(self.sim)
            success = np.asarray(ev.get("success", terminated), dtype=bool).reshape(self.num_envs)
            fail = np.asarray(ev.get("fail", terminated), dtype=bool).reshape(self.num_envs)
            info["success"], info["fail"] = success, fail
            terminated = success | fail
        truncated = (self.sim.episode_step >= self.episode_steps) & ~terminated
        return reward, terminated, truncated, info

    def step(self, actions):
        a = np.asarray(actions, dtype=float).reshape(self.num_envs, -1)
        self.sim.step(a)
        reward, terminated, truncated, info = self._outcome(a)
        obs = observe(self.sim, self.obs_extra_fn)
        done = terminated | truncated
        if done.any():
            info["final_obs"] = obs.copy()
            info["_final_obs"] = done.copy()
            self.sim.reset(np.flatnonzero(done))
            obs[done] = observe(self.sim, self.obs_extra_fn)[done]
        return obs, reward, terminated, truncated, info


class DexforgeEnv(gym.Env):
    """One world as a ``gymnasium.Env`` (what ``gymnasium.make("dexforge/Scene-v0", scene=...)`` returns)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        sim: BatchSim | None = None,
        *,
        scene=None,
        episode_steps: int | None = None,
        reward_fn: RewardFn | None = None,
        evaluate_fn: EvaluateFn | None = None,
        obs_extra_fn: ObsExtraFn | None = None,
        **kwargs,
    ):
        if sim is None:
            if scene is None:
                raise ValueError("DexforgeEnv needs a scene (SceneConfig, YAML path or built scene) or a BatchSim")
            sim = BatchSim.from_scene(scene, 1, **kwargs)
        if sim.num_envs != 1:
            raise ValueError("DexforgeEnv wraps a BatchSim with num_envs == 1; use DexforgeVectorEnv for more")
        self._vec = DexforgeVectorEnv(
            sim, episode_steps=episode_steps, reward_fn=reward_fn, evaluate_fn=evaluate_fn, obs_extra_fn=obs_extra_fn
        )
        self.sim = sim
        self.observation_space = self._vec.single_observation_space
        self.action_space = self._vec.single_action_space

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, _ = self._vec.reset(seed=seed)
        return obs[0], {}

    def step(self, action):
        a = np.asarray(action, dtype=float).reshape(1, -1)
        self.sim.step(a)
        reward, terminated, truncated, info = self._vec._outcome(a)
        obs = observe(self.sim, self._vec.obs_extra_fn)[0]
        info = {k: (v[0] if isinstance(v, np.ndarray) and v.shape[:1] == (1,) else v) for k, v in info.items()}
        return obs, float(reward[0]), bool(terminated[0]), bool(truncated[0]), info


def _door_env(**kwargs) -> DexforgeEnv:
    return DexforgeEnv(BatchSim.adroit_door(1, nthread=kwargs.pop("nthread", 1), **kwargs))


def _door_vec(num_envs: int = 1, max_episode_steps: int | None = None, **kwargs) -> DexforgeVectorEnv:
    return DexforgeVectorEnv(BatchSim.adroit_door(num_envs, **kwargs), episode_steps=max_episode_steps)


def _scene_vec(num_envs: int = 1, scene=None, max_episode_steps: int | None = None, **kwargs) -> DexforgeVectorEnv:
    return DexforgeVectorEnv(BatchSim.from_scene(scene, num_envs, **kwargs), episode_steps=max_episode_steps)


def register_envs() -> None:
    """Register ``dexforge/Scene-v0`` (kwarg ``scene``) and ``dexforge/AdroitDoor-v0``; idempotent."""
    reg = gym.envs.registry
    if "dexforge/Scene-v0" not in reg:
        gym.register(
            "dexforge/Scene-v0",
            entry_point="dexforge.sim.gym_env:DexforgeEnv",
            vector_entry_point="dexforge.sim.gym_env:_scene_vec",
            disable_env_checker=True,
        )
    if "dexforge/AdroitDoor-v0" not in reg:
        gym.register(
            "dexforge/AdroitDoor-v0",
            entry_point="dexforge.sim.gym_env:_door_env",
            vector_entry_point="dexforge.sim.gym_env:_door_vec",
            max_episode_steps=200,
            disable_env_checker=True,
        )


register_envs()
