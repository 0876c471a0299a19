"""Palm / end-effector pose IK on the arm joints, with mink (differential IK as a QP with joint limits).

:class:`DeltaPoseIK` serves the ``ee_delta`` action type of :class:`~dexforge.sim.batch.BatchSim` (one small
QP per world and control step) and :func:`solve_pose` solves an absolute pose for one configuration
(motion planning). Only the robot's ``arm`` joints move; every other DoF of the model is frozen.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dexforge.errors import ConfigError, require


@dataclass(frozen=True)
class IKSettings:
    """Differential IK settings."""

    iterations: int = 5
    """QP iterations per solve (each integrates ``dt``)."""
    dt: float = 0.05
    """Integration step of one iteration (s)."""
    damping: float = 1e-3
    """Levenberg-Marquardt damping of the QP."""
    position_cost: float = 1.0
    orientation_cost: float = 0.5
    solver: str = "daqp"
    """qpsolvers backend (daqp ships with mink)."""


class DeltaPoseIK:
    """Joint values of the ``arm`` group that move the EE site by a world-frame delta pose."""

    pos_scale = 0.02
    """Metres per control step at action 1 (``ee_delta`` action, first 3 entries)."""
    rot_scale = 0.1
    """Radians per control step at action 1 (axis-angle, entries 3..5)."""

    def __init__(self, model: mujoco.MjModel, layout, settings: IKSettings | None = None):
        mink = require("mink", "planning")
        arm = layout.groups.get("arm")
        if arm is None or len(arm) == 0:
            raise ConfigError("palm/EE pose IK needs a robot with an 'arm' joint group", "robot")
        self.settings = settings or IKSettings()
        self.model = model
        self.layout = layout
        self.arm = np.asarray(arm, dtype=np.int64)
        self.arm_qadr = layout.qpos_adr[self.arm]
        arm_dofs = set(layout.dof_adr[self.arm].tolist())
        self._frozen = [d for d in range(model.nv) if d not in arm_dofs]
        self._config = mink.Configuration(model)
        site = model.site(layout.ee_site_id).name
        s = self.settings
        self._task = mink.FrameTask(site, "site", position_cost=s.position_cost, orientation_cost=s.orientation_cost)
        self._limits = [mink.ConfigurationLimit(model)]
        self._constraints = [mink.DofFreezingTask(model, dof_indices=self._frozen)] if self._frozen else []
        self._mink = mink

    def solve(self, qpos: np.ndarray, target_pos: np.ndarray, target_quat: np.ndarray) -> np.ndarray:
        """Arm joint values [n, A] reaching EE poses (pos [n, 3], quat [n, 4] w-first) from ``qpos`` [n, nq]."""
        mink, s = self._mink, self.settings
        out = np.zeros((len(qpos), len(self.arm)))
        for i in range(len(qpos)):
            self._config.update(np.asarray(qpos[i], dtype=float))
            target = mink.SE3.from_rotation_and_translation(mink.SO3(np.asarray(target_quat[i], float)), target_pos[i])
            self._task.set_target(target)
            for _ in range(s.iterations):
                vel = mink.solve_ik(
                    self._config,
                    [self._task],
                    s.dt,
                    s.solver,
                    damping=s.damping,
                    limits=self._limits,
                    constraints=self._constraints,
                )
                self._config.integrate_inplace(vel, s.dt)
            out[i] = self._config.q[self.arm_qadr]
        return out

    def solve_delta(self, qpos: np.ndarray, pose: np.ndarray, dpos: np.ndarray, drot: np.ndarray) -> np.ndarray:
        """Arm joint values [n, A] for the current EE ``pose`` [n, 7] moved by world-frame ``dpos`` [n, 3] (m)
        and axis-angle ``drot`` [n, 3] (rad)."""
        from dexforge.utils.quat import quat_mul

        angle = np.linalg.norm(drot, axis=-1, keepdims=True)  # [n, 1]
        axis = np.where(angle > 1e-12, drot / np.maximum(angle, 1e-12), np.array([1.0, 0.0, 0.0]))
        dq = np.concatenate([np.cos(angle / 2), np.sin(angle / 2) * axis], -1)  # [n, 4]
        return self.solve(qpos, pose[:, :3] + dpos, quat_mul(dq, pose[:, 3:]))


def solve_pose(
    model: mujoco.MjModel, layout, qpos: np.ndarray, pos, quat, settings: IKSettings | None = None
) -> np.ndarray:
    """Full qpos [nq] with the arm joints moved so the EE site reaches (pos, quat); one configuration."""
    s = settings or IKSettings(iterations=50, dt=0.1)
    ik = DeltaPoseIK(model, layout, s)
    q = np.asarray(qpos, dtype=float).copy()
    q[ik.arm_qadr] = ik.solve(q[None], np.asarray(pos, float)[None], np.asarray(quat, float)[None])[0]
    return q
