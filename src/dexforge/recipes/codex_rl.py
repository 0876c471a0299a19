"""CoDex holistic policy learning (A.4): the grasp-move-actuate primitive as a one-step ``VecTask``.

Each episode is one primitive execution: the policy sees the selected grasp candidate -- relative hand pose
(6: palm position in the tool frame, rotation vector), candidate finger joints (16), activation finger
index (1, scaled to [0, 1]) -- and outputs the 38-D primitive parameters (``codex_primitive``). The episode
ends after the primitive (``dones`` all True, every world re-drawn: candidate round-robin, randomized tool
placement), as in the paper's PPO with ``n_steps = 1``.

Reward (paper Table 2; weights in :class:`RewardConfig`)::

    R = (w_up R_upright + w_al R_align + w_f R_force
         + w'_st S_stable + w'_li S_lift + w'_al S_align + w'_f S_force + w'_co S_collision
         + w'_succ S_success) / norm,     R = 0 when the tool drifted > reset_drift in the hand

R_upright = tool-up . goal-up (clipped at 0); R_align = exp(-d / 0.05) (1 + cos) / 2 of the effect point's
distance d and the functional axis's cosine to the goal; R_force = min(activation level, 1) (how far the
mechanism moved toward its threshold); S_force = activation-finger contact force >= force_thresh;
S_collision = the hand never penetrated the target object; S_align = d <= align_dist and 1 - cos <= align_dir.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch

from dexforge.recipes.codex_primitive import ACTION_DIM, OBS_DIM, Episode, GraspMoveActuate, Outcome
from dexforge.utils.quat import quat_error


@dataclass(frozen=True)
class RewardConfig:
    """Table 2 of the paper (weights and thresholds)."""

    w_stable: float = 1.0
    """Flag weight of S_stable (drift <= stable_dist)."""
    w_lift: float = 1.0
    """Flag weight of S_lift (height gain >= lift_min)."""
    w_upright: float = 1.0
    w_align_flag: float = 1.0
    w_align: float = 2.0
    w_force: float = 1.0
    w_force_flag: float = 1.0
    w_collision: float = 1.0
    w_success: float = 5.0
    """Holistic bonus."""
    norm: float = 15.0
    align_dist: float = 0.03
    """m (paper: 0.03)."""
    align_dir: float = 0.01
    """1 - cos (paper: 0.01)."""
    force_thresh: float = 0.6
    """N on the activation finger (paper: 0.6, unit marked '?')."""
    reset_drift: float = 0.15
    """m of drift of the tool in the hand above which the reward is 0 (paper: 0.15)."""

    def as_dict(self) -> dict:
        return asdict(self)


def reward_terms(out: Outcome, cfg: RewardConfig) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Total reward [N] and the named unweighted terms of one batch of outcomes."""
    align_shaped = np.exp(-out.eff_dist / 0.05) * (1 + out.axis_cos) / 2
    terms = {
        "stable": out.stable.astype(float),
        "lift": out.lifted.astype(float),
        "upright": np.clip(out.upright_cos, 0.0, 1.0),
        "align_flag": ((out.eff_dist <= cfg.align_dist) & (1 - out.axis_cos <= cfg.align_dir)).astype(float),
        "align": align_shaped,
        "force": np.clip(out.act_level, 0.0, 1.0),
        "force_flag": (out.finger_force >= cfg.force_thresh).astype(float),
        "collision": (~out.collision).astype(float),
        "success": out.holistic.astype(float),
    }
    w = {"stable": cfg.w_stable, "lift": cfg.w_lift, "upright": cfg.w_upright, "align_flag": cfg.w_align_flag,
         "align": cfg.w_align, "force": cfg.w_force, "force_flag": cfg.w_force_flag,
         "collision": cfg.w_collision, "success": cfg.w_success}
    total = sum(w[k] * v for k, v in terms.items()) / cfg.norm
    total = np.where(out.drift > cfg.reset_drift, 0.0, total)
    return total, terms


def observe(ep: Episode) -> np.ndarray:
    """Policy input [N, 23]: palm position (tool frame) 3, rotation vector 3, joints 16, finger / 3."""
    rv = quat_error(ep.hand_quat, np.broadcast_to([1.0, 0, 0, 0], ep.hand_quat.shape))
    return np.concatenate([ep.hand_pos, rv, ep.joints, ep.finger[:, None] / 3.0], -1).astype(np.float32)


class CodexTask:
    """N worlds, each one grasp-move-actuate episode per step (implements ``learn.vec_task.VecTask``)."""

    max_episode_length = 1
    device = "cpu"

    def __init__(self, prim: GraspMoveActuate, draw, reward: RewardConfig | None = None, seed: int = 0):
        """``draw(rng, n) -> (Episode, tool_pos [n, 3], tool_quat [n, 4])`` samples candidates and placements."""
        self.prim, self.draw = prim, draw
        self.reward_cfg = reward or RewardConfig()
        self.num_envs = prim.sim.num_envs
        self.num_obs, self.num_actions = OBS_DIM, ACTION_DIM
        self.rng = np.random.default_rng(seed)
        self._ep: Episode | None = None
        self._place = None

    def _next(self) -> torch.Tensor:
        self._ep, pos, quat = self.draw(self.rng, self.num_envs)
        self._place = (pos, quat)
        return torch.as_tensor(observe(self._ep))

    def reset(self) -> torch.Tensor:
        return self._next()

    def step(self, actions: torch.Tensor):
        if self._ep is None:
            self._next()
        self.prim.sim.reset()
        self.prim.place_tool(*self._place)
        out = self.prim.run(self._ep, actions.detach().cpu().numpy())
        total, terms = reward_terms(out, self.reward_cfg)
        obs = self._next()
        n = self.num_envs
        extras = {"time_outs": torch.zeros(n, dtype=torch.bool), "success": torch.as_tensor(out.holistic),
                  "terms": {k: torch.as_tensor(v, dtype=torch.float32) for k, v in terms.items()}}
        return obs, torch.as_tensor(total, dtype=torch.float32), torch.ones(n, dtype=torch.bool), extras


__all__ = ["CodexTask", "RewardConfig", "observe", "reward_terms"]
