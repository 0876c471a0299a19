"""Success rate of a policy on a :class:`~dexforge.learn.vec_task.VecTask`: the first ``episodes`` episodes
that end, counted by whether they ended in success (all worlds stepped together; auto-reset)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from dexforge.learn.vec_task import VecTask


@dataclass
class VecEvalResult:
    """Outcome of :func:`evaluate`."""

    episodes: int
    """Episodes counted."""
    successes: int
    """Episodes that ended in success."""
    mean_length: float
    """Mean control steps per counted episode."""

    @property
    def success_rate(self) -> float:
        return self.successes / max(self.episodes, 1)


def zero_actions(task: VecTask) -> Callable[[torch.Tensor], torch.Tensor]:
    """The policy that always sends action 0 (a primitive alone, or holding still)."""
    return lambda obs: torch.zeros(task.num_envs, task.num_actions)


def evaluate(task: VecTask, policy: Callable[[torch.Tensor], torch.Tensor], *, episodes: int | None = None,
             max_steps: int | None = None) -> VecEvalResult:
    """Roll ``policy`` (obs [N, O] -> actions [N, A]) from a fresh ``task.reset()``; each world counts its first
    episode only (so every episode starts from a reset drawn the same way). ``episodes`` defaults to N."""
    n = task.num_envs
    want = n if episodes is None else min(int(episodes), n)
    obs = task.reset()
    counted = torch.zeros(n, dtype=torch.bool)  # [N] world's first episode finished
    succ = torch.zeros(n, dtype=torch.bool)
    length = torch.zeros(n, dtype=torch.long)
    limit = max_steps or task.max_episode_length + 1
    with torch.inference_mode():
        for t in range(limit):
            obs, _, dones, extras = task.step(torch.as_tensor(policy(obs), dtype=torch.float32))
            new = dones & ~counted
            succ |= new & extras["success"]
            length[new] = t + 1
            counted |= new
            if bool(counted[:want].all()):
                break
    k = counted[:want]
    return VecEvalResult(int(k.sum()), int((succ[:want] & k).sum()), float(length[:want][k].float().mean())
                         if bool(k.any()) else 0.0)
