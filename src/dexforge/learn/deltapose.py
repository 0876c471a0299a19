"""Δ-pose arm tasks on a :class:`~dexforge.sim.BatchSim` (IKER's action space), as :class:`VecTask` s.

Action (per world, in [-1, 1]): ``[dx, dy, dz]`` (× ``pos_scale`` m), then ``[rx, ry, rz]`` (× ``rot_scale`` rad,
axis-angle) when ``rotation``, then the gripper opening (-1 closed, +1 open; absolute over the gripper joint's
range) when ``gripper``. The EE target is moved by the delta, its position clipped to
the workspace box; the position target integrates the actions and stays within ``max_lead`` steps of the
EE (so a blocked arm does not wind up); without ``rotation`` the target orientation stays the episode's start orientation (no
drift). :class:`~dexforge.control.ik.BatchedDeltaPoseIK` turns the targets of all worlds into arm joint targets
in one batched solve.

A task subclass builds the scene (:meth:`scene_objects`, :meth:`randomization`) and gives, on torch tensors
``[N, ...]``: the reward terms (:meth:`terms`, weighted by ``cfg.weights``), the success test (:meth:`success`),
its observation entries (:meth:`observe_task`) and the goals it samples at reset (:meth:`reset_task`). The
base does the IK, auto-reset, time-outs and the ``success_bonus``. By default success ends the episode, so
the shaping terms are distances with negative weights (every step before success costs; ending early pays):
measured on reach, positive shaping plus a remaining-steps bonus reached 0.36-0.44 success at 80k env steps,
distance penalties 1.00 at 60k (deterministic policy, 64 fresh worlds). Lift is the exception
(``end_on_success`` off, positive terms, a binary gripper; see its module).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from dexforge.control.ik import BatchedDeltaPoseIK, DLSSettings
from dexforge.errors import ConfigError


@dataclass
class DeltaPoseConfig:
    """Settings shared by every Δ-pose task (a task's ``default_config()`` fills its own values)."""

    num_envs: int = 64
    """Parallel worlds N."""
    episode_steps: int = 50
    """Control steps (20 Hz) before a time-out."""
    robot: str = "franka_gripper"
    """Robot id (needs an ``arm`` group and an EE site)."""
    start_ee: tuple[float, float, float] | None = None
    """EE site position at reset (world, m; the arm joints come from the IK); None: the robot's home pose."""
    pos_scale: float = 0.03
    """EE translation per control step at action 1 (m)."""
    max_lead: float = 2.0
    """The position target stays within ``max_lead * pos_scale`` of the EE (no wind-up against contacts)."""
    rotation: bool = False
    """Three axis-angle action entries (else the start orientation is held)."""
    rot_scale: float = 0.1
    """EE rotation per control step at action 1 (rad)."""
    gripper: bool = True
    """One gripper action entry (else the gripper holds ``gripper_hold``)."""
    gripper_hold: float = 1.0
    """Gripper opening held when ``gripper`` is off (-1 closed .. 1 open)."""
    gripper_binary: bool = False
    """The gripper entry is binary (> 0: fully open, <= 0: closed) instead of an absolute opening; then the
    deterministic policy acts on the sign of its mean, not on a mean that sits near a closing threshold."""
    workspace_lo: tuple[float, float, float] = (-0.3, -0.35, 0.05)
    """Lower corner of the EE target box (world, m)."""
    workspace_hi: tuple[float, float, float] = (0.3, 0.35, 0.45)
    """Upper corner of the EE target box (world, m)."""
    ik_iterations: int = 2
    """DLS iterations per control step (targets move at most ``pos_scale`` per step)."""
    weights: dict[str, float] = field(default_factory=dict)
    """Reward term name -> weight, over the task's defaults (penalties: positive term, negative weight)."""
    success_bonus: float = 1.0
    """Reward paid on each step the task succeeds (once when ``end_on_success``)."""
    end_on_success: bool = True
    """Success ends the episode. Off: every episode runs ``episode_steps`` and the success it reports is the
    task's test on its last step (a task with positive shaping then does not lose reward by succeeding)."""
    seed: int = 0
    """Seed of the sim's per-world generators and of the task's goal sampling."""
    nthread: int | None = None
    """Simulation threads (None: ``DEXFORGE_SIM_THREADS`` or the CPU count)."""


class DeltaPoseTask:
    """Base of the Δ-pose tasks (see the module docstring)."""

    device = "cpu"
    name = "deltapose"

    def __init__(self, cfg: DeltaPoseConfig):
        from dexforge.scene.config import SceneConfig
        from dexforge.sim import BatchSim

        if cfg.num_envs < 1:
            raise ConfigError("must be >= 1", "num_envs")
        if cfg.episode_steps < 1:
            raise ConfigError("must be >= 1", "episode_steps")
        self.cfg = cfg
        robot: dict[str, Any] = {"name": cfg.robot}
        scene = SceneConfig(name=self.name, robot=robot, objects=self.scene_objects(),
                            randomization=self.randomization())
        if cfg.start_ee is not None:  # arm joints that put the EE at start_ee (same orientation), by the IK
            probe = BatchSim.from_scene(scene, 1, nthread=1)
            ik = BatchedDeltaPoseIK(probe.model, probe.layout, DLSSettings(iterations=50))
            q0 = probe.layout.init_qpos[None].copy()
            arm_q = ik.solve(q0, np.asarray(cfg.start_ee, dtype=float)[None], probe.ee_pose[:, 3:])[0]
            names = [probe.model.joint(int(j)).name.split("/")[-1] for j in ik.arm_jnt]
            robot["init_qpos"] = {nm: float(v) for nm, v in zip(names, arm_q, strict=True)}
            scene = SceneConfig(name=self.name, robot=robot, objects=self.scene_objects(),
                                randomization=self.randomization())
        self.sim = BatchSim.from_scene(scene, cfg.num_envs, seed=cfg.seed, nthread=cfg.nthread)
        sim = self.sim
        sim.set_control_mode("both", action_type="delta")
        lay = sim.layout
        self.num_envs = cfg.num_envs
        self.max_episode_length = cfg.episode_steps
        self.ik = BatchedDeltaPoseIK(sim.model, lay, DLSSettings(iterations=cfg.ik_iterations))
        self.arm = np.asarray(lay.groups["arm"], dtype=np.int64)  # [7] robot joint indices
        grip = lay.groups.get("gripper", np.zeros(0, np.int64))
        self.grip = np.asarray(grip, dtype=np.int64)  # [G]
        self.grip_range = lay.joint_range[self.grip] if len(self.grip) else np.zeros((0, 2))  # [G, 2]
        self.num_actions = 3 + (3 if cfg.rotation else 0) + (1 if cfg.gripper else 0)
        self.ws_lo = np.asarray(cfg.workspace_lo, dtype=float)
        self.ws_hi = np.asarray(cfg.workspace_hi, dtype=float)
        self.gen = torch.Generator().manual_seed(cfg.seed)
        self.steps = torch.zeros(self.num_envs, dtype=torch.long)  # [N]
        self.hold_quat = sim.ee_pose[:, 3:].copy()  # [N, 4] start orientation per world
        self.tpos = sim.ee_pose[:, :3].copy()  # [N, 3] EE position target (integrates the actions)
        self._qfull = np.tile(sim.model.qpos0, (self.num_envs, 1))  # [N, nq] IK input (arm entries filled)
        w = {**self.default_weights(), **cfg.weights}
        self.weights = {k: float(v) for k, v in w.items()}
        self.reset_task(torch.arange(self.num_envs))
        self.num_obs = int(self._observe().shape[1])

    # ------------------------------------------------------------------------------ task interface
    def scene_objects(self) -> list[dict[str, Any]]:
        """Scene objects (scene YAML ``objects`` entries)."""
        return []

    def randomization(self) -> dict[str, Any]:
        """Scene ``randomization`` (applied by the sim at every reset)."""
        return {}

    def default_weights(self) -> dict[str, float]:
        """Reward term weights."""
        return {}

    def reset_task(self, ids: torch.Tensor) -> None:
        """Sample goals for the reset worlds ``ids`` [n] (after the sim reset them)."""

    def terms(self, action: torch.Tensor) -> dict[str, torch.Tensor]:
        """Unweighted reward terms, each [N]."""
        raise NotImplementedError

    def success(self) -> torch.Tensor:
        """bool [N]: the task is solved in this state."""
        raise NotImplementedError

    def observe_task(self) -> list[torch.Tensor]:
        """Task observation entries, each [N, D]."""
        return []

    def update_task(self) -> None:
        """Advance per-world task state (e.g. a hold counter) after each control step, before the terms."""

    # --------------------------------------------------------------------------------- helpers
    @property
    def ee_pos(self) -> torch.Tensor:
        """EE site position [N, 3] (world, m)."""
        return self.sim.torch.ee_pose[:, :3]

    def uniform(self, n: int, lo, hi) -> torch.Tensor:
        """[n, D] uniform samples in the box [lo, hi] from the task's generator (float64)."""
        lo_t, hi_t = torch.as_tensor(lo, dtype=torch.float64), torch.as_tensor(hi, dtype=torch.float64)
        return lo_t + (hi_t - lo_t) * torch.rand((n, len(lo_t)), generator=self.gen, dtype=torch.float64)

    # ------------------------------------------------------------------------------------- VecTask
    def _observe(self) -> torch.Tensor:
        s = self.sim.torch
        q = s.robot_qpos  # [N, J]
        parts = [q, s.robot_qvel * 0.1, s.ee_pose] + self.observe_task()
        return torch.cat([p.reshape(self.num_envs, -1).double() for p in parts], -1).float()

    def _reset(self, ids: np.ndarray) -> None:
        self.sim.reset(ids)
        self.hold_quat[ids] = self.sim.ee_pose[ids, 3:]
        self.tpos[ids] = self.sim.ee_pose[ids, :3]
        self.steps[torch.from_numpy(ids)] = 0
        self.reset_task(torch.from_numpy(ids))

    def reset(self) -> torch.Tensor:
        self._reset(np.arange(self.num_envs))
        return self._observe()

    def apply(self, a: np.ndarray) -> None:
        """Action [N, A] in [-1, 1] -> EE targets -> one batched IK solve -> joint targets; one control step."""
        sim, cfg = self.sim, self.cfg
        pose = sim.ee_pose  # [N, 7]
        lead = cfg.max_lead * cfg.pos_scale
        tpos = np.clip(self.tpos + a[:, :3] * cfg.pos_scale, pose[:, :3] - lead, pose[:, :3] + lead)
        tpos = self.tpos = np.clip(tpos, self.ws_lo, self.ws_hi)  # [N, 3]
        if cfg.rotation:
            from dexforge.utils.quat import quat_mul

            drot = a[:, 3:6] * cfg.rot_scale  # [N, 3]
            ang = np.linalg.norm(drot, axis=-1, keepdims=True)
            axis = np.where(ang > 1e-12, drot / np.maximum(ang, 1e-12), np.array([1.0, 0.0, 0.0]))
            tquat = quat_mul(np.concatenate([np.cos(ang / 2), np.sin(ang / 2) * axis], -1), pose[:, 3:])
        else:
            tquat = self.hold_quat
        q = self._qfull
        q[:, self.ik.arm_qadr] = sim.robot_qpos[:, self.arm]
        targets = sim.robot_qpos_target.copy()  # [N, J]
        targets[:, self.arm] = self.ik.solve(q, tpos, tquat)
        if len(self.grip):
            g = a[:, -1:] if cfg.gripper else np.full((self.num_envs, 1), cfg.gripper_hold)  # [N, 1]
            if cfg.gripper and cfg.gripper_binary:
                g = np.where(g > 0.0, 1.0, -1.0)
            lo, hi = self.grip_range[:, 0], self.grip_range[:, 1]
            targets[:, self.grip] = lo + (np.clip(g, -1, 1) + 1.0) * 0.5 * (hi - lo)
        sim.set_joint_targets(targets)
        sim.step()

    def step(self, actions: torch.Tensor):
        a = actions.detach().double().clamp(-1.0, 1.0).reshape(self.num_envs, self.num_actions)
        self.apply(a.numpy())
        self.update_task()
        terms = self.terms(a)
        zero = torch.zeros(self.num_envs, dtype=torch.float64)
        rew = sum((w * terms.get(k, zero).double() for k, w in self.weights.items()), zero)
        success = self.success()
        self.steps += 1
        rew = rew + success.double() * self.cfg.success_bonus
        ended = success if self.cfg.end_on_success else torch.zeros_like(success)  # [N] ended by success
        time_outs = (self.steps >= self.max_episode_length) & ~ended
        dones = ended | time_outs
        if bool(dones.any()):
            self._reset(torch.nonzero(dones).squeeze(-1).numpy())
        extras = {"time_outs": time_outs, "success": success, "terms": {k: v.float() for k, v in terms.items()}}
        return self._observe(), rew.float(), dones, extras
