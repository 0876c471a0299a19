"""Stable-Baselines3 PPO on a :class:`~dexforge.learn.vec_task.VecTask` — the bench comparison only.

:func:`make_sb3_vec_env` presents the N worlds as an SB3 ``VecEnv`` (numpy in and out, one SB3 env per world,
``terminal_observation`` in the infos of finished worlds: the VecTask auto-resets, so the reset observation
stands in for it, as both trainers then bootstrap time-outs from the same observation). :func:`train_sb3`
trains SB3's PPO with the same hyperparameters (:class:`~dexforge.learn.ppo.PPOConfig`; the same tanh and
update-thread choice, :mod:`dexforge.learn.cpu_speed`) and returns a policy
with :func:`dexforge.learn.ppo.load_policy`'s signature; with ``save_dir`` it keeps the model, its normalizer and
``sb3.json`` (budget, env steps, seconds), which :func:`load_sb3` turns back into that policy (the bench's
``--resume`` evaluates a finished SB3 run instead of retraining it). ``pip install 'dexforge[rl]'`` installs SB3.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dexforge.learn.ppo import PPOConfig
from dexforge.learn.vec_task import VecTask


def make_sb3_vec_env(task: VecTask):
    """An SB3 ``VecEnv`` over ``task``."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecEnv

    class TaskVecEnv(VecEnv):
        def __init__(self):
            self.task = task
            obs_space = gym.spaces.Box(-np.inf, np.inf, (task.num_obs,), np.float32)
            act_space = gym.spaces.Box(-1.0, 1.0, (task.num_actions,), np.float32)
            super().__init__(task.num_envs, obs_space, act_space)
            self._actions = np.zeros((task.num_envs, task.num_actions), dtype=np.float32)
            self.successes = 0
            self.episodes = 0
            self.task_seconds = 0.0  # time inside task.step (the bench's own-action ratio)

        def reset(self):
            self.reset_infos = [{} for _ in range(self.num_envs)]
            return self.task.reset().numpy()

        def step_async(self, actions):
            self._actions = np.asarray(actions, dtype=np.float32)

        def step_wait(self):
            t0 = time.perf_counter()
            obs, rew, dones, extras = self.task.step(torch.from_numpy(self._actions))
            self.task_seconds += time.perf_counter() - t0
            obs_np, d = obs.numpy(), dones.numpy()
            infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
            to, su = extras["time_outs"].numpy(), extras["success"].numpy()
            for w in np.flatnonzero(d):  # SB3's interface is per world; this loop is the comparison's cost
                infos[w] = {"terminal_observation": obs_np[w], "TimeLimit.truncated": bool(to[w]),
                            "is_success": bool(su[w])}
            self.episodes += int(d.sum())
            self.successes += int((d & su).sum())
            return obs_np, rew.numpy(), d, infos

        def close(self):
            pass

        def get_attr(self, attr_name, indices=None):
            return [getattr(self.task, attr_name, None)] * len(self._idx(indices))

        def set_attr(self, attr_name, value, indices=None):
            setattr(self.task, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [None] * len(self._idx(indices))

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._idx(indices))

        def seed(self, seed=None):
            return [seed] * self.num_envs

        def _idx(self, indices):
            if indices is None:
                return range(self.num_envs)
            return [indices] if isinstance(indices, int) else list(indices)

    return TaskVecEnv()


def _iteration_timer(update_threads: int, between=None, task_clock=None):
    """An SB3 callback recording the wall time of each iteration (rollout start to the next rollout start, less
    the time of ``between``, a function it calls before each rollout after the first); it also gives SB3's update the thread count dexforge's would get (:class:`~dexforge.learn.cpu_speed.UpdateThreads`:
    the update runs between a rollout's end and the next rollout's start)."""
    from stable_baselines3.common.callbacks import BaseCallback

    from dexforge.learn.cpu_speed import UpdateThreads

    class IterationTimer(BaseCallback):
        def __init__(self):
            super().__init__()
            self.starts: list[float] = []
            self.seconds: list[float] = []
            self.task_seconds: list[float] = []
            self._task0 = 0.0
            self.chooser, self.roll_threads = UpdateThreads(update_threads), torch.get_num_threads()
            self.update: tuple[int, float] | None = None

        def _on_rollout_start(self) -> None:
            now = time.perf_counter()
            if self.starts:
                self.seconds.append(now - self.starts[-1])
                if task_clock is not None:
                    self.task_seconds.append(task_clock() - self._task0)
            if between is not None and self.starts:
                between()
            self.starts.append(time.perf_counter())
            self._task0 = task_clock() if task_clock is not None else 0.0
            if self.update is not None:
                self.chooser.record(self.update[0], now - self.update[1])
                self.update = None
            torch.set_num_threads(self.roll_threads)

        def _on_rollout_end(self) -> None:
            n = self.chooser.choose()
            torch.set_num_threads(n)
            self.update = (n, time.perf_counter())

        def _on_step(self) -> bool:
            return True

    return IterationTimer()


def train_sb3(task: VecTask, cfg: PPOConfig, *, total_env_steps: int, seed: int = 0, iteration_seconds=None,
              save_dir: str | Path | None = None, between_iterations=None, iteration_task_seconds=None):
    """SB3 PPO on ``task`` with ``cfg``; returns (policy obs -> actions, seconds, env steps done).
    ``iteration_seconds``: a list that receives the wall time of each whole iteration but the last.
    ``between_iterations``: a function called between iterations, outside their timing (the bench's sim window).
    ``iteration_task_seconds``: a list that receives, per timed iteration, the seconds spent inside ``task.step``.
    ``save_dir``: keep the trained run there (see :func:`load_sb3`)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    vec = raw = make_sb3_vec_env(task)
    if cfg.normalize:
        vec = VecNormalize(vec, norm_obs=True, norm_reward=True, gamma=cfg.gamma, clip_obs=10.0)
    n = task.num_envs
    from dexforge.learn.cpu_speed import FastTanh

    act = {"tanh": FastTanh, "elu": torch.nn.ELU, "relu": torch.nn.ReLU}.get(cfg.activation, torch.nn.Tanh)
    model = PPO("MlpPolicy", vec, learning_rate=cfg.learning_rate, n_steps=cfg.n_steps,
                batch_size=min(cfg.batch_size, cfg.n_steps * n), n_epochs=cfg.n_epochs, gamma=cfg.gamma,
                gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_range, ent_coef=cfg.ent_coef, vf_coef=cfg.vf_coef,
                max_grad_norm=cfg.max_grad_norm, seed=seed, device="cpu", verbose=0,
                target_kl=None, policy_kwargs={"net_arch": list(cfg.net_arch), "log_std_init": cfg.log_std_init,
                                               "activation_fn": act})
    timer = _iteration_timer(cfg.update_threads, between_iterations, lambda: raw.task_seconds)
    t0 = time.perf_counter()
    try:
        model.learn(total_timesteps=total_env_steps, callback=timer)
    finally:
        torch.set_num_threads(timer.roll_threads)
    seconds = time.perf_counter() - t0
    if iteration_seconds is not None:
        iteration_seconds += timer.seconds
    if iteration_task_seconds is not None:
        iteration_task_seconds += timer.task_seconds
    norm = vec if isinstance(vec, VecNormalize) else None
    if save_dir is not None:
        from dexforge.utils.io import atomic_write_json

        d = Path(save_dir)
        d.mkdir(parents=True, exist_ok=True)
        model.save(d / "model.zip")
        if norm is not None:
            norm.save(str(d / "vecnormalize.pkl"))
        atomic_write_json(d / "sb3.json", {"budget": int(total_env_steps), "env_steps": int(model.num_timesteps),
                                           "seconds": seconds, "seed": seed, "ppo": cfg.to_dict()})
    return _policy(model, norm), seconds, int(model.num_timesteps)


def load_sb3(save_dir: str | Path, task: VecTask):
    """A run kept by :func:`train_sb3` (``save_dir``): (policy, ``sb3.json`` contents), or None when there is none."""
    d = Path(save_dir)
    if not (d / "sb3.json").is_file() or not (d / "model.zip").is_file():
        return None
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    meta = json.loads((d / "sb3.json").read_text())
    model = PPO.load(d / "model.zip", device="cpu")
    norm = None
    if (d / "vecnormalize.pkl").is_file():
        norm = VecNormalize.load(str(d / "vecnormalize.pkl"), make_sb3_vec_env(task))
        norm.training = False
    return _policy(model, norm), meta


def _policy(model, norm):
    """The deterministic policy of an SB3 model (``norm``: its VecNormalize or None), clipped to [-1, 1]."""

    def policy(obs) -> torch.Tensor:
        o = np.asarray(obs, dtype=np.float32)
        if norm is not None:
            o = norm.normalize_obs(o)
        a, _ = model.predict(o, deterministic=True)
        return torch.as_tensor(np.clip(a, -1, 1), dtype=torch.float32)

    return policy
