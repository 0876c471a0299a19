"""Push: slide a 4 cm cube across the table to a random target, gripper closed (Δ-position actions)."""

from __future__ import annotations

import torch

from dexforge.learn.deltapose import DeltaPoseConfig, DeltaPoseTask
from dexforge.learn.ppo import PPOConfig
from dexforge.learn.scratch import SCRATCH_TASKS, ScratchTask

CUBE = "cube"
CUBE_HALF = 0.02
"""Half edge of the cube (m); its origin is its bottom face centre."""
CUBE_START = (0.0, 0.0)
"""Nominal cube position (world xy, m); the scene randomizes it by ``START_NOISE``."""
START_NOISE = 0.03
"""Uniform half-width of the cube's start xy (m)."""
GOAL_OFFSET_LO = (0.08, -0.06)
"""Goal offset box from the nominal start (m): ahead of the cube (away from the robot), up to 6 cm to either
side (with the start noise, push directions within about ±40° of straight ahead). A ±12 cm band plateaued at
0.5 training success by 124k env steps."""
GOAL_OFFSET_HI = (0.15, 0.06)
PUSH_HEIGHT = 0.045
"""EE site height above the cube centre when pushing (m): the fingertips sit 0.043 m below the EE site."""
START_EE = (-0.09, 0.0, 0.07)
"""EE site at reset (m): behind the cube on the robot's side, fingertips just above the table."""
SUCCESS_DIST = 0.03
"""Cube-to-goal xy distance counted as placed (m)."""


class PushTask(DeltaPoseTask):
    name = "push"

    def scene_objects(self):
        return [{"name": CUBE, "asset": "primitive/box", "size": [2 * CUBE_HALF] * 3,
                 "pos": [CUBE_START[0], CUBE_START[1], 0.0]}]

    def randomization(self):
        return {"object_pos": START_NOISE}

    def default_weights(self) -> dict[str, float]:
        return {"reach": -0.5, "push": -2.0, "action": -0.01}

    def reset_task(self, ids: torch.Tensor) -> None:
        if not hasattr(self, "goal"):
            self.goal = torch.zeros(self.num_envs, 2, dtype=torch.float64)  # [N, 2] on the table
        lo = (CUBE_START[0] + GOAL_OFFSET_LO[0], CUBE_START[1] + GOAL_OFFSET_LO[1])
        hi = (CUBE_START[0] + GOAL_OFFSET_HI[0], CUBE_START[1] + GOAL_OFFSET_HI[1])
        self.goal[ids] = self.uniform(len(ids), lo, hi)

    def cube(self) -> torch.Tensor:
        c = self.sim.torch.object_pos(CUBE).clone()  # [N, 3] bottom centre
        c[:, 2] += CUBE_HALF
        return c

    def cube_goal_dist(self) -> torch.Tensor:
        return torch.linalg.norm(self.cube()[:, :2] - self.goal, dim=-1)  # [N]

    def terms(self, action: torch.Tensor) -> dict[str, torch.Tensor]:
        c = self.cube()
        # the pushing point: behind the cube on the goal's far side
        d = self.goal - c[:, :2]
        u = d / torch.linalg.norm(d, dim=-1, keepdim=True).clamp_min(1e-6)  # [N, 2]
        behind = torch.cat([c[:, :2] - (CUBE_HALF + 0.02) * u, c[:, 2:] + PUSH_HEIGHT], -1)  # [N, 3]
        reach = torch.tanh(5.0 * torch.linalg.norm(self.ee_pos - behind, dim=-1))
        return {"reach": reach, "push": torch.tanh(5.0 * self.cube_goal_dist()), "action": (action**2).sum(-1)}

    def success(self) -> torch.Tensor:
        return self.cube_goal_dist() < SUCCESS_DIST

    def observe_task(self) -> list[torch.Tensor]:
        c = self.cube()
        g = torch.cat([self.goal, torch.full((self.num_envs, 1), CUBE_HALF, dtype=torch.float64)], -1)
        return [c, self.sim.torch.object_quat(CUBE), c - self.ee_pos, g, g - c]


def default_config() -> DeltaPoseConfig:
    return DeltaPoseConfig(episode_steps=40, gripper=False, gripper_hold=-1.0, start_ee=START_EE,
                           workspace_lo=(-0.25, -0.3, 0.05), workspace_hi=(0.3, 0.3, 0.3))


def ppo_config() -> PPOConfig:
    return PPOConfig(learning_rate=1e-3, gamma=0.98, n_steps=16, batch_size=256, n_epochs=5, net_arch=[128, 128],
                     activation="elu", ent_coef=0.0, log_std_init=-0.7, max_grad_norm=1.0)


SCRATCH_TASKS.register("push", ScratchTask(PushTask, default_config, ppo_config, budget=200_000,
                                           description="cube to a table target (3 cm), gripper closed"))
