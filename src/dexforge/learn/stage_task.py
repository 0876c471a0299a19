"""A GenDexHand stage (:class:`~dexforge.learn.stage_env.StageEnv`) as a :class:`~dexforge.learn.vec_task.VecTask`.

The generated reward and success code already run on torch views of the sim (``EnvView``); this adapter keeps
their outputs as tensors, does the episode bookkeeping (step counts, success bonus, time-outs) on ``[N]``
tensors, and resets finished worlds in one batched call. Observations are zero-copy tensors over the
stage's float32 observation array.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from dexforge.learn.stage_env import StageEnv


def _t(x) -> torch.Tensor:
    return x if isinstance(x, torch.Tensor) else torch.from_numpy(np.asarray(x))


class StageTask:
    """VecTask over a stage: ``step(actions [N, A])`` -> obs [N, O], reward [N], dones [N], extras."""

    device = "cpu"

    def __init__(self, stage: StageEnv):
        self.stage = stage
        self.num_envs = stage.num_envs
        self.num_actions = stage.action_dim
        self.num_obs = stage.obs_dim
        self.max_episode_length = stage.episode_steps
        self.steps = torch.zeros(self.num_envs, dtype=torch.long)  # [N] steps in the current episode
        names = list(stage.fns.weights)
        self._w = torch.tensor([stage.fns.weights[k] for k in names], dtype=torch.float64)  # [K]
        self._w_names = names

    def reset(self) -> torch.Tensor:
        self.stage.reset_worlds(np.arange(self.num_envs))
        self.steps.zero_()
        return _t(self.stage.observe())

    def _reward(self, a: np.ndarray) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        st = self.stage
        total, terms = st.fns.reward(st.view, torch.from_numpy(a))
        terms = {k: _t(v).double().reshape(self.num_envs) for k, v in terms.items()}
        if self._w_names:
            zero = torch.zeros(self.num_envs, dtype=torch.float64)
            stacked = torch.stack([terms.get(k, zero) for k in self._w_names], -1)  # [N, K]
            return stacked @ self._w, terms
        return _t(total).double().reshape(self.num_envs), terms

    def step(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, dict[str, Any]]:
        st = self.stage
        a = actions.detach().double().clamp(-1.0, 1.0).reshape(self.num_envs, self.num_actions).numpy()
        if st.prior is not None:
            st._residual_step(a)
        else:
            from dexforge.sim.safe_step import safe_step

            safe_step(st.sim, a)
        st.view.refresh()
        rew, terms = self._reward(a)
        out = st.fns.success(st.view)
        fail = _t(out["fail"]).bool().reshape(self.num_envs)
        success = _t(out["success"]).bool().reshape(self.num_envs) & ~fail
        self.steps += 1
        terminated = success | fail
        if st.success_bonus:
            # ending an episode in success must beat collecting per-step reward until the limit
            rew = rew + success.double() * st.success_bonus * (self.max_episode_length - self.steps + 1).double()
        time_outs = (self.steps >= self.max_episode_length) & ~terminated
        dones = terminated | time_outs
        if bool(dones.any()):
            ids = torch.nonzero(dones).squeeze(-1).numpy()
            st.reset_worlds(ids)
            self.steps[dones] = 0
        obs = _t(st.observe())
        return obs, rew.float(), dones, {"time_outs": time_outs, "success": success,
                                         "terms": {k: v.float() for k, v in terms.items()}}
