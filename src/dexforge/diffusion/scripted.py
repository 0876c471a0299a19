"""Scripted door-opening demonstrator (replaces D4RL's teleoperated data, which cannot be downloaded).

Phases: reach a point in front of the handle, close the fingers, press the lever down while rolling the
forearm until the latch is released, then pull the handle along the door's arc towards the target hinge
angle. Palm targets are turned into arm joint targets with damped least-squares IK on a kinematic copy
of the model. Adroit's arm actuators are affine (``force = kp*ctrl - kb*q``), so the joint equilibrium
is ``q = kp/kb * ctrl``; commands are scaled by that ratio.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_FINGERS = [7, 8, 9, 11, 12, 13, 15, 16, 17, 20, 21, 22]
_THUMB = np.array([0.3, 1.1, 0.1, 0.4, -0.9])


@dataclass
class DoorScriptConfig:
    """Knobs of the scripted door controller."""

    goal: float = 1.57
    """Target hinge angle (rad)."""
    latch_release: float = 1.35
    """Latch angle (rad) after which the controller starts pulling."""
    arm_rate: float = 0.05
    """Max change of an arm joint target per step (rad or m)."""
    noise: float = 0.0
    """Std of Gaussian noise added to the normalized actions (demo diversity)."""
    reach_steps: int = 40
    """Steps spent approaching the handle."""
    grasp_steps: int = 15
    """Steps spent closing the fingers."""


class DoorScript:
    """Stateful scripted policy for ``AdroitHandDoor-v1`` (widened model)."""

    def __init__(self, env, cfg: DoorScriptConfig, rng: np.random.Generator):
        import mujoco

        self._mj = mujoco
        self.u = env.unwrapped
        self.m = self.u.model
        self.cfg = cfg
        self.rng = rng
        self.kd = mujoco.MjData(self.m)
        self.ratio = -self.m.actuator_biasprm[:, 1] / self.m.actuator_gainprm[:, 0]  # [28]
        self.gid = self.u.grasp_site_id
        self.hid = self.u.handle_site_id
        self.reset()

    def reset(self) -> None:
        self.t = 0
        self.q = self.u.data.qpos[:28].copy()  # [28] joint targets
        self.roll = 0.0

    def _ik(self, target: np.ndarray, iters: int = 12) -> np.ndarray:
        m, kd, mj = self.m, self.kd, self._mj
        kd.qpos[:] = self.u.data.qpos
        kd.qpos[:4] = self.q[:4]
        jac = np.zeros((3, m.nv))
        for _ in range(iters):
            mj.mj_kinematics(m, kd)
            mj.mj_comPos(m, kd)
            mj.mj_jacSite(m, kd, jac, None, self.gid)
            J = jac[:, :3]  # [3, 3] palm wrt ARTz, ARRx, ARRy
            err = target - kd.site_xpos[self.gid]
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), err)
            kd.qpos[:3] = np.clip(kd.qpos[:3] + dq, m.jnt_range[:3, 0], m.jnt_range[:3, 1])
        return kd.qpos[:3].copy()

    def _handle_at(self, dhinge: float, dlatch: float) -> np.ndarray:
        kd = self.kd
        kd.qpos[:] = self.u.data.qpos
        kd.qpos[28] += dhinge
        kd.qpos[29] += dlatch
        self._mj.mj_kinematics(self.m, kd)
        return kd.site_xpos[self.hid].copy()

    def act(self) -> np.ndarray:
        """Normalized action in [-1, 1] for the current sim state."""
        d, c = self.u.data, self.cfg
        handle = d.site_xpos[self.hid].copy()
        hinge, latch = float(d.qpos[28]), float(d.qpos[29])
        off = np.array([0.0, -0.02, 0.0])
        if self.t < c.reach_steps:
            target, grip = handle + np.array([0.0, -0.07, 0.0]), 0.0
        elif self.t < c.reach_steps + c.grasp_steps:
            target, grip = handle + off, min(1.0, (self.t - c.reach_steps) / (0.7 * c.grasp_steps))
        else:
            grip = 1.0
            if latch < c.latch_release and hinge < 0.1:
                target = self._handle_at(0.0, 0.35) + off + np.array([0.0, 0.0, -0.02])
                self.roll = min(self.roll + 0.1, 2.0)
            else:
                target = self._handle_at(float(np.clip(c.goal - hinge, -0.25, 0.25)), 0.0) + off
        qdes = self._ik(target)
        self.q[:3] += np.clip(qdes - self.q[:3], -c.arm_rate, c.arm_rate)
        self.q[3] = self.roll
        self.q[_FINGERS] = 1.4 * grip
        self.q[23:28] = _THUMB * grip
        a = (self.q * self.ratio - self.u.act_mean) / self.u.act_rng
        if c.noise > 0:
            a = a + self.rng.normal(0.0, c.noise, size=a.shape)
        self.t += 1
        return np.clip(a, -1.0, 1.0).astype(np.float32)
