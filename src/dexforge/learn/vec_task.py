"""The batched-RL interface every trainer and task in dexforge meets (**contract**).

A :class:`VecTask` is N worlds of one task stepped together, with torch tensors in and out::

    obs = task.reset()                                   # [N, O] float32
    obs, reward, dones, extras = task.step(actions)      # actions [N, A] in [-1, 1]
    # reward [N] float32, dones [N] bool,
    # extras = {"time_outs": [N] bool, "success": [N] bool, "terms": {name: [N] float}}

Worlds that are done (success, failure or the step limit) are reset inside ``step`` (auto-reset): the
returned ``obs`` rows of those worlds are the first observation of their next episode. ``time_outs`` marks
the done worlds that ended at the step limit (PPO bootstraps their value); ``success`` the done-or-not worlds
whose success test holds at this step; ``terms`` the unweighted reward terms, logged by name. No per-world
Python loop runs on the hot path.

GenDexHand stages (:class:`~dexforge.learn.stage_task.StageTask`), the from-scratch Δ-pose tasks
(:mod:`dexforge.learn.scratch`), IKER and CoDex tasks implement it; :func:`dexforge.learn.ppo.train` trains any
of them.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import torch

from dexforge.errors import ConfigError


@runtime_checkable
class VecTask(Protocol):
    """N worlds of one task, batched torch tensors in and out (see the module docstring)."""

    num_envs: int
    """Worlds N."""
    num_obs: int
    """Observation size O."""
    num_actions: int
    """Action size A (actions are normalized to [-1, 1])."""
    max_episode_length: int
    """Control steps after which an episode times out."""
    device: str
    """Torch device of every tensor ("cpu")."""

    def reset(self) -> torch.Tensor:
        """Reset every world; observations [N, O] float32."""
        ...

    def step(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, dict[str, Any]]:
        """One control step of every world (auto-reset); see the module docstring."""
        ...


def check_step_output(task: VecTask, out) -> None:
    """Raise :class:`ConfigError` naming the field when ``task.step``'s output breaks the contract."""
    obs, rew, dones, extras = out
    n = task.num_envs
    want = {"obs": (obs, (n, task.num_obs)), "reward": (rew, (n,)), "dones": (dones, (n,))}
    for name, (t, shape) in want.items():
        if not isinstance(t, torch.Tensor) or tuple(t.shape) != shape:
            got = tuple(t.shape) if isinstance(t, torch.Tensor) else type(t).__name__
            raise ConfigError(f"must be a tensor of shape {shape}; got {got}", name)
    if dones.dtype != torch.bool:
        raise ConfigError(f"must be bool; got {dones.dtype}", "dones")
    for key in ("time_outs", "success"):
        v = extras.get(key)
        if not isinstance(v, torch.Tensor) or v.dtype != torch.bool or tuple(v.shape) != (n,):
            raise ConfigError(f"must be a bool tensor of shape ({n},)", f"extras.{key}")
    for name, v in extras.get("terms", {}).items():
        if not isinstance(v, torch.Tensor) or tuple(v.shape) != (n,):
            raise ConfigError(f"must be a tensor of shape ({n},)", f"extras.terms.{name}")
    if not torch.isfinite(obs).all() or not torch.isfinite(rew).all():
        raise ConfigError("non-finite values", "obs" if not torch.isfinite(obs).all() else "reward")
