"""Reach: move the gripper's EE site to a random point in the workspace (3-D Δ-position actions)."""

from __future__ import annotations

import torch

from dexforge.learn.deltapose import DeltaPoseConfig, DeltaPoseTask
from dexforge.learn.ppo import PPOConfig
from dexforge.learn.scratch import SCRATCH_TASKS, ScratchTask

GOAL_LO = (-0.15, -0.2, 0.12)
"""Lower corner of the goal box (world, m; the table top is z = 0, the EE starts at about (-0.04, 0, 0.40))."""
GOAL_HI = (0.15, 0.2, 0.35)
"""Upper corner of the goal box."""
SUCCESS_DIST = 0.02
"""EE-to-goal distance counted as reached (m)."""


class ReachTask(DeltaPoseTask):
    name = "reach"

    def default_weights(self) -> dict[str, float]:
        return {"dist": -1.0, "action": -0.01}

    def reset_task(self, ids: torch.Tensor) -> None:
        if not hasattr(self, "goal"):
            self.goal = torch.zeros(self.num_envs, 3, dtype=torch.float64)  # [N, 3]
        self.goal[ids] = self.uniform(len(ids), GOAL_LO, GOAL_HI)

    def dist(self) -> torch.Tensor:
        return torch.linalg.norm(self.ee_pos - self.goal, dim=-1)  # [N]

    def terms(self, action: torch.Tensor) -> dict[str, torch.Tensor]:
        return {"dist": torch.tanh(5.0 * self.dist()), "action": (action**2).sum(-1)}

    def success(self) -> torch.Tensor:
        return self.dist() < SUCCESS_DIST

    def observe_task(self) -> list[torch.Tensor]:
        return [self.goal, self.goal - self.ee_pos]


def default_config() -> DeltaPoseConfig:
    return DeltaPoseConfig(episode_steps=40, gripper=False, gripper_hold=1.0,
                           workspace_lo=(-0.3, -0.35, 0.08), workspace_hi=(0.3, 0.35, 0.45))


def ppo_config() -> PPOConfig:
    return PPOConfig(learning_rate=1e-3, gamma=0.98, n_steps=16, batch_size=256, n_epochs=5, net_arch=[64, 64],
                     activation="elu", ent_coef=0.0, log_std_init=-0.7, max_grad_norm=1.0)


SCRATCH_TASKS.register("reach", ScratchTask(ReachTask, default_config, ppo_config, budget=60_000,
                                            description="EE site to a random point (2 cm)"))
