"""The rsl-rl-lib glue: a :class:`~dexforge.learn.vec_task.VecTask` seen as an ``rsl_rl.env.VecEnv``.

Observations go out as a ``TensorDict`` with one group, ``policy`` (actor and critic both read it; rsl-rl's
``EmpiricalNormalization`` inside the models normalizes them). Actions come in unbounded from the Gaussian
policy and are clipped to [-1, 1] before the task sees them (the stored action stays unclipped, as rsl-rl
expects). Rewards are optionally scaled by the running standard deviation of the discounted return (the
SB3 ``VecNormalize`` recipe; rsl-rl has none), clipped to ``±clip_reward``.
"""

from __future__ import annotations

import time
from typing import Any

import torch

from dexforge.learn.vec_task import VecTask


class ReturnNormalizer:
    """Running variance of the discounted return; ``scale(r)`` divides rewards by its standard deviation."""

    def __init__(self, num_envs: int, gamma: float, clip: float = 10.0, eps: float = 1e-8):
        self.gamma, self.clip, self.eps = float(gamma), float(clip), float(eps)
        self.ret = torch.zeros(num_envs, dtype=torch.float64)  # [N] running discounted return
        self.mean = torch.zeros((), dtype=torch.float64)
        self.var = torch.ones((), dtype=torch.float64)
        self.count = 1e-4

    def scale(self, reward: torch.Tensor, dones: torch.Tensor) -> torch.Tensor:
        """Update the statistics with this step's returns, return the scaled reward [N] (float32)."""
        self.ret = self.ret * self.gamma + reward.double()
        b_mean, b_var, b_n = self.ret.mean(), self.ret.var(unbiased=False), self.ret.numel()
        delta, tot = b_mean - self.mean, self.count + b_n
        self.mean = self.mean + delta * b_n / tot
        self.var = (self.var * self.count + b_var * b_n + delta**2 * self.count * b_n / tot) / tot
        self.count = tot
        self.ret = torch.where(dones, torch.zeros_like(self.ret), self.ret)
        out = reward.double() / torch.sqrt(self.var + self.eps)
        return out.clamp(-self.clip, self.clip).float()

    def state_dict(self) -> dict[str, Any]:
        return {"mean": float(self.mean), "var": float(self.var), "count": float(self.count)}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        self.mean = torch.tensor(d["mean"], dtype=torch.float64)
        self.var = torch.tensor(d["var"], dtype=torch.float64)
        self.count = float(d["count"])


def _vec_env_base():
    from rsl_rl.env import VecEnv

    return VecEnv


def make_rsl_env(task: VecTask, *, normalize_reward: bool, gamma: float):
    """An ``rsl_rl.env.VecEnv`` over ``task`` (rsl-rl imported here: ``pip install 'dexforge[rl]'``)."""
    from tensordict import TensorDict

    base = _vec_env_base()

    class RslVecEnv(base):  # type: ignore[misc, valid-type]
        """rsl-rl's view of a VecTask; also accumulates per-term sums and episode outcomes for logging."""

        def __init__(self):
            self.task = task
            self.num_envs = task.num_envs
            self.num_actions = task.num_actions
            self.max_episode_length = task.max_episode_length
            self.episode_length_buf = torch.zeros(task.num_envs, dtype=torch.long)
            self.device = task.device
            self.cfg: dict = {}
            self.reward_norm = ReturnNormalizer(task.num_envs, gamma) if normalize_reward else None
            self._obs = self._wrap(task.reset())
            self.clear_stats()

        def _wrap(self, obs: torch.Tensor):
            return TensorDict({"policy": obs.float()}, batch_size=[self.num_envs])

        def get_observations(self):
            return self._obs

        def step(self, actions: torch.Tensor):
            t0 = time.perf_counter()
            obs, rew, dones, extras = self.task.step(actions.clamp(-1.0, 1.0))
            self.task_seconds += time.perf_counter() - t0
            self.episode_length_buf += 1
            self.episode_length_buf[dones] = 0
            self.raw_reward_sum += float(rew.sum())
            for k, v in extras.get("terms", {}).items():
                self.term_sums[k] = self.term_sums.get(k, 0.0) + float(v.float().mean())
            self.steps += 1
            d = dones.bool()
            self.done_count += int(d.sum())
            self.success_done += int((extras["success"] & d).sum())
            r = self.reward_norm.scale(rew, d) if self.reward_norm is not None else rew.float()
            self._obs = self._wrap(obs)
            return self._obs, r, d, {"time_outs": extras["time_outs"]}

        def clear_stats(self) -> None:
            self.term_sums: dict[str, float] = {}
            self.steps = 0
            self.raw_reward_sum = 0.0
            self.done_count = 0
            self.success_done = 0
            self.task_seconds = 0.0

        def pop_stats(self) -> dict[str, float]:
            """Per-step mean of each reward term, mean raw reward, success rate of the episodes that ended, and
            ``task_seconds``: the time spent inside ``task.step`` (physics, IK, reward, resets)."""
            n = max(self.steps, 1)
            out = {f"reward/{k}": v / n for k, v in self.term_sums.items()}
            out["reward/total"] = self.raw_reward_sum / (n * self.num_envs)
            out["rollout/episodes"] = float(self.done_count)
            out["task_seconds"] = self.task_seconds
            if self.done_count:
                out["rollout/success_rate"] = self.success_done / self.done_count
            self.clear_stats()
            return out

    return RslVecEnv()
