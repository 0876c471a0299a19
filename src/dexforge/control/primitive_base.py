"""Primitive base: shared settings (:class:`PrimitiveConfig`), batched palm-pose tracking on the arm joints
(:class:`PalmController`), the :class:`Primitive` interface and :class:`Hold`.

Palm-space motion uses :class:`PalmController`: damped least-squares resolved-rate IK on the arm joints from
``mj_jacSite`` (one scratch ``MjData``, a few microseconds per world), integrating the error into the arm's
position targets (so gravity sag is corrected). No QP per step: this is what keeps palm-space priors cheap
on a CPU.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dexforge.utils.quat import quat_error as _quat_err


@dataclass(frozen=True)
class PrimitiveConfig:
    """Shared settings of the primitives."""

    close_steps: int = 25
    """Control steps over which the grasp synergy closes the hand."""
    closure: float = 0.85
    """Fraction of each finger joint's range the closing posture uses (position actuators stop at contact,
    the remainder becomes squeeze)."""
    move_steps: int = 60
    """Control steps a palm-space motion (approach, lift, move, arc) takes to reach its goal."""
    lift_height: float = 0.14
    """Metres the lift primitive raises the palm (a bit above the usual 0.10 m success height)."""
    max_joint_step: float = 0.04
    """Largest arm joint-target change per control step (rad)."""
    damping: float = 0.05
    """Damping of the least-squares IK."""
    thumb_lead: int = 0
    """Control steps the thumb starts closing before the other fingers (0 = all at once). Free objects: the
    thumb opposes first, then the fingers wrap and push the object onto it (closing all at once tipped the
    bottle, docs/policy.md)."""
    still_joints: tuple[str, ...] = ()
    """Joint-name suffixes the grasp synergy leaves at their start value (free objects: ``LFJ4``, the little
    finger's metacarpal cupping, which otherwise reaches the object first and pushes it away)."""
    thumb_closure: float | None = None
    """Fraction of each thumb joint's range the closing posture uses (None: ``closure``). Below ``closure``
    the thumb opposes without pushing a free object off the palm."""
    integral: float = 0.0
    """Integral gain of the palm tracking (per control step, on the joint-space step): removes the steady
    error a P step on the measured joints leaves against gravity sag (~2 cm on a sideways-reaching UR10e);
    0 = P only."""


class PalmController:
    """Batched palm-pose tracking on the arm joints by damped least squares on the palm site Jacobian."""

    def __init__(self, sim, cfg: PrimitiveConfig | None = None):
        self.sim = sim
        self.cfg = cfg or PrimitiveConfig()
        self.model = sim.model
        self.data = mujoco.MjData(sim.model)
        lay = sim.layout
        self.arm = np.asarray(lay.groups["arm"], dtype=np.int64)  # [A] robot joint indices
        self.arm_dofs = lay.dof_adr[self.arm]
        self.site = int(lay.palm_site_id)
        self._jp = np.zeros((3, self.model.nv))
        self._jr = np.zeros((3, self.model.nv))
        self._acc = np.zeros((sim.num_envs, len(self.arm)))  # [N, A] integral of the joint steps

    def reset(self, ids: np.ndarray) -> None:
        """Clear the integral term of worlds ``ids``."""
        self._acc[ids] = 0.0

    def jacobians(self, ids: np.ndarray) -> np.ndarray:
        """Palm Jacobians [n, 6, A] (linear rows first) of worlds ``ids`` w.r.t. the arm joints."""
        state = self.sim.get_state()[ids]
        out = np.zeros((len(ids), 6, len(self.arm)))
        sig = mujoco.mjtState.mjSTATE_INTEGRATION
        for k in range(len(ids)):
            mujoco.mj_setState(self.model, self.data, state[k], sig)
            mujoco.mj_kinematics(self.model, self.data)
            mujoco.mj_comPos(self.model, self.data)
            mujoco.mj_jacSite(self.model, self.data, self._jp, self._jr, self.site)
            out[k, :3] = self._jp[:, self.arm_dofs]
            out[k, 3:] = self._jr[:, self.arm_dofs]
        return out

    def arm_step(self, ids: np.ndarray, pos: np.ndarray, quat: np.ndarray, arm_targets: np.ndarray) -> np.ndarray:
        """New arm targets [n, A]: ``arm_targets`` [n, A] plus the DLS step toward palm poses ``pos`` [n, 3],
        ``quat`` [n, 4] from the measured palm pose (rotation error weighted 0.3 m/rad)."""
        sim, c = self.sim, self.cfg
        e = np.concatenate([pos - sim.palm_pos[ids], 0.3 * _quat_err(quat, sim.palm_quat[ids])], -1)  # [n, 6]
        jac = self.jacobians(ids)
        free = np.isin(self.arm, sim.free_joint_ids)
        jac[:, :, ~free] = 0.0  # frozen arm joints do not move (lift_inspire: the shoulder lift alone)
        jac[:, 3:] *= 0.3 if free.sum() >= 6 else 0.0  # too few joints for the orientation: position only
        lam = c.damping**2 * np.eye(6)
        dq = np.einsum("nja,nj->na", jac, np.linalg.solve(jac @ jac.transpose(0, 2, 1) + lam, e[..., None])[..., 0])
        dq = np.clip(dq, -c.max_joint_step, c.max_joint_step)
        if c.integral > 0:
            self._acc[ids] = np.clip(self._acc[ids] + c.integral * dq, -0.2, 0.2)
            return arm_targets + dq + self._acc[ids]
        return arm_targets + dq


class Primitive:
    """Base: ``reset(ids)`` at episode starts, ``targets()`` -> joint targets [N, J] each control step."""

    uses_arm = False

    def __init__(self, sim, cfg: PrimitiveConfig | None = None):
        self.sim = sim
        self.cfg = cfg or PrimitiveConfig()
        n, lay = sim.num_envs, sim.layout
        self.t = np.zeros(n, dtype=np.int64)  # [N] steps since each world's episode start
        self.start_q = np.zeros((n, lay.num_joints))  # [N, J] joint targets at the episode start
        self.arm = np.asarray(lay.groups.get("arm", []), dtype=np.int64)
        self.hand = np.setdiff1d(np.asarray(lay.groups.get("hand", []), dtype=np.int64),
                                 np.asarray(lay.groups.get("wrist", []), dtype=np.int64))
        self._ctl = PalmController(sim, self.cfg) if len(self.arm) else None
        self.start_palm = np.zeros((n, 7))

    def reset(self, ids: np.ndarray) -> None:
        ids = np.asarray(ids, dtype=np.int64)
        self.t[ids] = 0
        self.start_q[ids] = self.sim.robot_qpos_target[ids]
        self.start_palm[ids] = self.sim.palm_pose[ids]
        if self._ctl is not None:
            self._ctl.reset(ids)
        self._reset(ids)

    def _reset(self, ids: np.ndarray) -> None:
        pass

    def targets(self) -> np.ndarray:
        """Joint targets [N, J] for this control step (advances the primitive's clock)."""
        out = self._targets()
        self.t += 1
        return out

    def _targets(self) -> np.ndarray:
        return self.start_q.copy()

    def _ramp(self, steps: int) -> np.ndarray:
        return np.clip((self.t + 1) / max(steps, 1), 0.0, 1.0)  # [N]

    def _palm_track(self, out: np.ndarray, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
        ids = np.arange(self.sim.num_envs)
        cur = self.sim.robot_qpos[:, self.arm]  # P form on the measured joints (an integrator on the
        # targets oscillates against the position servos)
        out[:, self.arm] = self._ctl.arm_step(ids, pos, quat, cur)
        return out


class Hold(Primitive):
    """Every joint holds its episode-start target (the residual alone acts)."""

