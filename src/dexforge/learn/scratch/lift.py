"""Lift: grasp a 4 cm cube from the table and hold it above a height (Δ-position + binary gripper actions).

Success: the cube's bottom has been above ``lift_height`` for the last ``hold_steps`` control steps when the
episode ends. Why the defaults (measured, 128 worlds, deterministic policy on 64 fresh worlds, docs/rl.md):

* episodes do not end at success (``end_on_success`` off) and the terms are positive (Isaac Lab's Franka lift:
  reach ``1 - tanh(d / 0.05)``, grasp, a ``lifted`` step reward once the grasped cube is off the table, then the
  height fraction while grasped): when success ended the episode, a positive-shaped policy gave up its remaining
  reward by succeeding (that form: 0.25 training success at 100k, 0/64 at 203k; the penalty form 0.00 at 300k);
* the gripper entry is binary (> 0 open): the deterministic policy then matches the stochastic one (0.88 vs
  0.86 at 353k env steps) instead of a mean opening near the closing threshold;
* the EE starts 11 cm above the nominal cube, fingers open, and its target stays 6.5 cm or more above the
  table: lower, the closing fingertips drag on the table and stall (a scripted top-down grasp lifted 0/16);
* the fingers take about 12 control steps to close on the cube, so the episode (40 steps) leaves room for
  descending, closing, lifting and the 10-step hold (a scripted grasp that lifts after 13 steps: 32/32).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from dexforge.learn.deltapose import DeltaPoseConfig, DeltaPoseTask
from dexforge.learn.ppo import PPOConfig
from dexforge.learn.scratch import SCRATCH_TASKS, ScratchTask

CUBE = "cube"
CUBE_HALF = 0.02
"""Half edge of the cube (m); its origin is its bottom face centre."""
START_EE = (0.0, 0.0, 0.11)
"""EE site at reset (m): above the nominal cube, fingertips (0.043 m below the site) 3.7 cm over its top."""
TOUCH_FORCE = 0.5
"""Contact force per finger counted as touching (N)."""
REACH_SCALE = 0.05
"""Length scale of the reach term ``1 - tanh(d / REACH_SCALE)`` (m)."""
CLOSE_SCALE = 0.02
"""Length scale of the ``close`` term: the closed fraction of the gripper times ``1 - tanh(d / CLOSE_SCALE)`` (m).
Its default weight is 0: at weight 1 the policy grasped more at 95k-104k env steps (0.48 vs 0.21 of the steps)
but lifted less (0.05 vs 0.14); that run was stopped at 126k."""
LIFTED_HEIGHT = 0.01
"""Cube bottom height above which a grasped cube counts as off the table for the ``lifted`` term (m)."""
TH, FF = 0, 1
"""Finger-group indices of the two fingers in ``contact_forces`` (th, ff, mf, rf, lf, palm)."""


@dataclass
class LiftConfig(DeltaPoseConfig):
    """Δ-pose settings plus the lift task's own."""

    lift_height: float = 0.05
    """Height of the cube's bottom above the table counted as lifted (m)."""
    hold_steps: int = 10
    """Consecutive control steps above ``lift_height`` that count as success (0.5 s at 20 Hz)."""
    start_noise: float = 0.02
    """Uniform half-width of the cube's start xy (m)."""


class LiftTask(DeltaPoseTask):
    name = "lift"

    def scene_objects(self):
        return [{"name": CUBE, "asset": "primitive/box", "size": [2 * CUBE_HALF] * 3, "pos": [0.0, 0.0, 0.0]}]

    def randomization(self):
        return {"object_pos": self.cfg.start_noise}

    def default_weights(self) -> dict[str, float]:
        return {"reach": 1.0, "close": 0.0, "grasp": 1.0, "lifted": 2.0, "height": 4.0, "action": -0.01}

    def reset_task(self, ids: torch.Tensor) -> None:
        if not hasattr(self, "held"):
            self.held = torch.zeros(self.num_envs, dtype=torch.long)  # [N] consecutive steps above the height
        self.held[ids] = 0

    def cube(self) -> torch.Tensor:
        c = self.sim.torch.object_pos(CUBE).clone()  # [N, 3] bottom centre -> centre
        c[:, 2] += CUBE_HALF
        return c

    def height(self) -> torch.Tensor:
        return self.cube()[:, 2] - CUBE_HALF  # [N] cube bottom above the table

    def grasp_point(self) -> torch.Tensor:
        return self.sim.torch.fingertip_pos.mean(1)  # [N, 3] between the two fingertips

    def grasped(self) -> torch.Tensor:
        f = self.sim.torch.contact_forces(CUBE)  # [N, 6]
        return (f[:, TH] > TOUCH_FORCE) & (f[:, FF] > TOUCH_FORCE)  # [N]

    def update_task(self) -> None:
        above = self.height() > self.cfg.lift_height
        self.held.add_(1).mul_(above)  # in place: the counter is made outside inference mode

    def terms(self, action: torch.Tensor) -> dict[str, torch.Tensor]:
        d = torch.linalg.norm(self.grasp_point() - self.cube(), dim=-1)  # [N]
        grasp = self.grasped().double()
        h = self.height()
        lo, hi = (float(x) for x in self.grip_range[0])
        closed = (hi - self.sim.torch.robot_qpos[:, int(self.grip[0])]) / (hi - lo)  # [N] 0 open .. 1 shut
        return {"reach": 1.0 - torch.tanh(d / REACH_SCALE), "close": closed * (1.0 - torch.tanh(d / CLOSE_SCALE)),
                "grasp": grasp,
                "lifted": (h > LIFTED_HEIGHT).double() * grasp,
                "height": h.clamp(0.0, self.cfg.lift_height) / self.cfg.lift_height * grasp,
                "action": (action[:, :3] ** 2).sum(-1)}  # the binary gripper entry is free

    def success(self) -> torch.Tensor:
        return self.held >= self.cfg.hold_steps

    def observe_task(self) -> list[torch.Tensor]:
        c = self.cube()
        return [c, self.sim.torch.object_quat(CUBE), c - self.grasp_point(), self.sim.torch.fingertip_pos,
                (self.held.double() / self.cfg.hold_steps).clamp(max=1.0)[:, None]]


def default_config() -> LiftConfig:
    return LiftConfig(episode_steps=40, gripper=True, gripper_binary=True, start_ee=START_EE,
                      end_on_success=False, workspace_lo=(-0.15, -0.15, 0.065), workspace_hi=(0.15, 0.15, 0.25))


def ppo_config() -> PPOConfig:
    return PPOConfig(learning_rate=1e-3, gamma=0.98, n_steps=24, batch_size=1024, n_epochs=5, net_arch=[128, 128],
                     activation="elu", ent_coef=0.0, log_std_init=-0.5, max_grad_norm=1.0, checkpoint_every=50_000)


SCRATCH_TASKS.register("lift", ScratchTask(LiftTask, default_config, ppo_config, budget=600_000, num_envs=128,
                                           description="grasp the cube, hold it 5 cm up for 10 steps"))
