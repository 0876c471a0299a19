"""Lift: grasp a 4 cm cube from the table and raise it above a height (Δ-position + gripper actions)."""

from __future__ import annotations

import torch

from dexforge.learn.deltapose import DeltaPoseConfig, DeltaPoseTask
from dexforge.learn.ppo import PPOConfig
from dexforge.learn.scratch import SCRATCH_TASKS, ScratchTask

CUBE = "cube"
CUBE_HALF = 0.02
"""Half edge of the cube (m); its origin is its bottom face centre."""
START_NOISE = 0.03
"""Uniform half-width of the cube's start xy (m)."""
LIFT_HEIGHT = 0.08
"""Height of the cube's bottom above the table counted as lifted (m)."""
TOUCH_FORCE = 0.5
"""Contact force per finger counted as touching (N)."""


class LiftTask(DeltaPoseTask):
    name = "lift"

    def scene_objects(self):
        return [{"name": CUBE, "asset": "primitive/box", "size": [2 * CUBE_HALF] * 3, "pos": [0.0, 0.0, 0.0]}]

    def randomization(self):
        return {"object_pos": START_NOISE}

    def default_weights(self) -> dict[str, float]:
        return {"reach": 0.5, "grasp": 0.5, "lift": 2.0, "action": -0.01}

    def cube(self) -> torch.Tensor:
        c = self.sim.torch.object_pos(CUBE).clone()  # [N, 3]
        c[:, 2] += CUBE_HALF
        return c

    def terms(self, action: torch.Tensor) -> dict[str, torch.Tensor]:
        c = self.cube()
        # positive shaping (unlike reach and push): measured, it reached 0.25 training success at 100k env steps,
        # where the penalty form (reach/no-grasp/below-height) had 0.00 at 300k
        reach = 1.0 - torch.tanh(10.0 * torch.linalg.norm(self.ee_pos - c, dim=-1))
        f = self.sim.torch.contact_forces(CUBE)  # [N, 6] th, ff, mf, rf, lf, palm
        grasp = ((f[:, 0] > TOUCH_FORCE) & (f[:, 1] > TOUCH_FORCE)).double()
        height = (c[:, 2] - CUBE_HALF).clamp(0.0, LIFT_HEIGHT) / LIFT_HEIGHT
        return {"reach": reach, "grasp": grasp, "lift": height * grasp, "action": (action**2).sum(-1)}

    def success(self) -> torch.Tensor:
        return self.cube()[:, 2] - CUBE_HALF > LIFT_HEIGHT

    def observe_task(self) -> list[torch.Tensor]:
        c = self.cube()
        return [c, self.sim.torch.object_quat(CUBE), c - self.ee_pos, self.sim.torch.fingertip_pos]


def default_config() -> DeltaPoseConfig:
    return DeltaPoseConfig(episode_steps=60, gripper=True,
                           workspace_lo=(-0.25, -0.3, 0.02), workspace_hi=(0.3, 0.3, 0.3))


def ppo_config() -> PPOConfig:
    return PPOConfig(learning_rate=1e-3, gamma=0.98, n_steps=24, batch_size=768, n_epochs=4, net_arch=[128, 128],
                     ent_coef=0.0, log_std_init=-0.5)


SCRATCH_TASKS.register("lift", ScratchTask(LiftTask, default_config, ppo_config, budget=1_000_000,
                                           description="grasp the cube and raise it 8 cm"))
