"""Palm / end-effector pose IK on the arm joints.

* :class:`BatchedDeltaPoseIK` (the hot path; ``DeltaPoseIK`` is its name for the ``ee_delta`` action type of
  :class:`~dexforge.sim.batch.BatchSim`): damped least squares on the Jacobians of all N worlds at once, from
  a batched forward kinematics of the arm chain over ``qpos`` (numpy, no per-world loop, no MjData);
  joint limits are respected by projecting each iterate onto them.
* :class:`MinkPoseIK` and :func:`solve_pose`: mink's QP differential IK for one-off targets (one world).

Only the robot's ``arm`` joints move; every other DoF of the model keeps its value.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dexforge.errors import ConfigError, require
from dexforge.utils.quat import quat_from_mat


def delta_pose_target(pose: np.ndarray, dpos: np.ndarray, drot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Target (pos [N, 3], quat [N, 4]) of EE ``pose`` [N, 7] moved by world-frame ``dpos`` [N, 3] (m) and
    axis-angle ``drot`` [N, 3] (rad), the rotation applied on the left (world frame)."""
    from dexforge.utils.quat import quat_from_axis_angle_batch, quat_mul

    angle = np.linalg.norm(drot, axis=-1, keepdims=True)  # [N, 1]
    axis = np.where(angle > 1e-12, drot / np.maximum(angle, 1e-12), np.array([1.0, 0.0, 0.0]))  # [N, 3]
    dq = quat_from_axis_angle_batch(axis, angle[:, 0])  # [N, 4]
    return pose[:, :3] + dpos, quat_mul(dq, pose[:, 3:])


def arm_indices(layout) -> tuple[np.ndarray, np.ndarray]:
    """The ``arm`` group's robot-joint indices [A] and their qpos addresses [A]; an error without an arm."""
    arm = layout.groups.get("arm")
    if arm is None or len(arm) == 0:
        raise ConfigError("palm/EE pose IK needs a robot with an 'arm' joint group", "robot")
    arm = np.asarray(arm, dtype=np.int64)
    return arm, np.asarray(layout.qpos_adr[arm], dtype=np.int64)


def mink_arm_problem(mink, model: mujoco.MjModel, site: str, arm_dofs, *, position_cost: float,
                     orientation_cost: float, lm_damping: float = 0.0):
    """mink's pieces for moving only the arm: a frame task on ``site``, the joint-limit constraint, and every
    DoF outside ``arm_dofs`` (dof addresses) frozen exactly. Returns (task, limits, constraints)."""
    keep = {int(d) for d in np.asarray(arm_dofs).ravel()}
    frozen = [d for d in range(model.nv) if d not in keep]
    task = mink.FrameTask(site, "site", position_cost=position_cost, orientation_cost=orientation_cost,
                          lm_damping=lm_damping)
    constraints = [mink.DofFreezingTask(model, dof_indices=frozen)] if frozen else []
    return task, [mink.ConfigurationLimit(model)], constraints


def mink_iterate(mink, conf, tasks, *, iterations: int, dt: float, damping: float, limits, constraints,
                 solver: str = "daqp", stop=None) -> None:
    """Integrate mink's QP differential IK on ``conf`` in place: up to ``iterations`` steps of ``dt``;
    ``stop()`` (optional) is asked before each step and ends the loop when it returns True."""
    for _ in range(iterations):
        if stop is not None and stop():
            return
        vel = mink.solve_ik(conf, tasks, dt, solver, damping=damping, limits=limits, constraints=constraints)
        conf.integrate_inplace(vel, dt)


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


class MinkPoseIK:
    """Joint values of the ``arm`` group that reach EE site poses, one mink QP per world (one-off targets)."""

    pos_scale = 0.02
    """Metres per control step at action 1 (``ee_delta`` action, first 3 entries)."""
    rot_scale = 0.1
    """Radians per control step at action 1 (axis-angle, entries 3..5)."""

    def __init__(self, model: mujoco.MjModel, layout, settings: IKSettings | None = None):
        mink = require("mink", "planning")
        self.settings = settings or IKSettings()
        self.model, self.layout = model, layout
        self.arm, self.arm_qadr = arm_indices(layout)
        self._config = mink.Configuration(model)
        s = self.settings
        self._task, self._limits, self._constraints = mink_arm_problem(
            mink, model, model.site(layout.ee_site_id).name, layout.dof_adr[self.arm],
            position_cost=s.position_cost, orientation_cost=s.orientation_cost)
        self._mink = mink

    def solve(self, qpos: np.ndarray, target_pos: np.ndarray, target_quat: np.ndarray) -> np.ndarray:
        """Arm joint values [n, A] reaching EE poses (pos [n, 3], quat [n, 4] w-first) from ``qpos`` [n, nq]."""
        mink, s = self._mink, self.settings
        out = np.zeros((len(qpos), len(self.arm)))
        for i in range(len(qpos)):
            self._config.update(np.asarray(qpos[i], dtype=float))
            target = mink.SE3.from_rotation_and_translation(mink.SO3(np.asarray(target_quat[i], float)), target_pos[i])
            self._task.set_target(target)
            mink_iterate(mink, self._config, [self._task], iterations=s.iterations, dt=s.dt, damping=s.damping,
                         solver=s.solver, limits=self._limits, constraints=self._constraints)
            out[i] = self._config.q[self.arm_qadr]
        return out

    def solve_delta(self, qpos: np.ndarray, pose: np.ndarray, dpos: np.ndarray, drot: np.ndarray) -> np.ndarray:
        """Arm joint values [n, A] for the current EE ``pose`` [n, 7] moved by world-frame ``dpos`` [n, 3] (m)
        and axis-angle ``drot`` [n, 3] (rad)."""
        return self.solve(qpos, *delta_pose_target(pose, dpos, drot))


def solve_pose(
    model: mujoco.MjModel, layout, qpos: np.ndarray, pos, quat, settings: IKSettings | None = None
) -> np.ndarray:
    """Full qpos [nq] with the arm joints moved so the EE site reaches (pos, quat); one configuration."""
    s = settings or IKSettings(iterations=50, dt=0.1)
    ik = MinkPoseIK(model, layout, s)
    q = np.asarray(qpos, dtype=float).copy()
    q[ik.arm_qadr] = ik.solve(q[None], np.asarray(pos, float)[None], np.asarray(quat, float)[None])[0]
    return q


_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)
_SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)


@dataclass(frozen=True)
class DLSSettings:
    """Damped-least-squares settings of :class:`BatchedDeltaPoseIK`."""

    iterations: int = 3
    """Gauss-Newton iterations per solve (forward kinematics + one DLS step each)."""
    damping: float = 0.05
    """Damping lambda of ``dq = J^T (J J^T + lambda^2 I)^-1 e`` (m, rad): bounds the step near singularities."""
    rot_weight: float = 0.5
    """Weight of the orientation rows relative to the position rows (m per rad)."""
    max_step: float = 0.3
    """Largest joint step per iteration (rad, infinity norm)."""


class BatchedDeltaPoseIK:
    """Arm joint values moving the EE site of N worlds to target poses, all worlds at once.

    Forward kinematics of the chain world -> EE-site body runs on ``qpos`` [N, nq] with MuJoCo's rules
    (``mj_kinematics``): a body's frame is its parent's moved by ``body_pos``/``body_quat``; a hinge rotates it
    by ``q - qpos0`` about ``jnt_axis`` through ``jnt_pos``; a slide translates along the axis. The site
    Jacobian column of hinge j is ``[a_j x (p - c_j); a_j]`` (world axis a_j, anchor c_j), of a slide
    ``[a_j; 0]`` (as ``mj_jacSite``). Each iteration takes ``dq = J^T (J J^T + lambda^2 I)^-1 e`` with the
    pose error ``e = [p* - p; w * log(R* R^T)]``, clips it to ``max_step`` and projects ``q`` onto the joint
    limits.
    """

    pos_scale = 0.02
    """Metres per control step at action 1 (``ee_delta`` action, first 3 entries)."""
    rot_scale = 0.1
    """Radians per control step at action 1 (axis-angle, entries 3..5)."""

    def __init__(self, model: mujoco.MjModel, layout, settings: DLSSettings | None = None):
        self.settings = settings or DLSSettings()
        self.model, self.layout = model, layout
        self.arm, self.arm_qadr = arm_indices(layout)  # [A] robot-joint indices, [A] qpos addresses
        self.site = int(layout.ee_site_id)
        chain = []
        b = int(model.site_bodyid[self.site])
        while b > 0:
            chain.append(b)
            b = int(model.body_parentid[b])
        self.chain = chain[::-1]  # world child -> EE body
        jnt_of_q = {int(model.jnt_qposadr[j]): j for j in range(model.njnt)}
        self.arm_jnt = np.asarray([jnt_of_q[int(a)] for a in self.arm_qadr], dtype=np.int64)  # [A]
        for b in self.chain:
            for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
                if int(model.jnt_type[j]) not in (_HINGE, _SLIDE):
                    raise ConfigError("batched IK supports hinge and slide joints on the arm chain", "robot")
        lo, hi = model.jnt_range[self.arm_jnt, 0], model.jnt_range[self.arm_jnt, 1]
        limited = model.jnt_limited[self.arm_jnt].astype(bool)
        self.lo = np.where(limited, lo, -np.inf)  # [A]
        self.hi = np.where(limited, hi, np.inf)  # [A]
        self._compile_chain()

    # --------------------------------------------------------------------------------- kinematics
    def _compile_chain(self) -> None:
        """Fold the chain into constant 4x4 transforms between joints: ``T = F_1 M_1(q) F_2 M_2(q) ... F_site``
        with ``M`` a rotation about (hinge) or translation along (slide) the joint's local axis."""
        m = self.model
        fixed = np.eye(4)
        self._steps: list[tuple[np.ndarray, int, int, np.ndarray, np.ndarray, np.ndarray]] = []
        for b in self.chain:
            fixed = fixed @ _homog(m.body_pos[b], m.body_quat[b])
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                jp = np.asarray(m.jnt_pos[j], dtype=float)
                axis = np.asarray(m.jnt_axis[j], dtype=float)
                k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
                self._steps.append((fixed @ _homog(jp, None), int(m.jnt_type[j]), int(m.jnt_qposadr[j]), axis, k,
                                    k @ k))
                fixed = _homog(-jp, None)
        self._site_fixed = fixed @ _homog(m.site_pos[self.site], m.site_quat[self.site])
        col = {int(j): i for i, j in enumerate(self.arm_jnt)}
        jnts = [j for b in self.chain for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])]
        self._cols = [col.get(int(j)) for j in jnts]

    def forward(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """EE site pose and the arm Jacobian from ``qpos`` [N, nq]: pos [N, 3], quat [N, 4], jac [N, 6, A].

        Frames are kept as rotation [N, 3, 3] and origin [N, 3]; products with the constant chain matrices are
        2-D GEMMs over the stacked rows (``R.reshape(-1, 3) @ F``)."""
        n = len(qpos)
        qpos0 = self.model.qpos0
        rot = np.broadcast_to(np.eye(3), (n, 3, 3))  # [N, 3, 3] world <- current frame
        org = np.zeros((n, 3))  # [N, 3]
        anchors, axes = [], []
        for (f, kind, adr, axis, k, k2) in self._steps:
            org = org + (rot.reshape(-1, 3) @ f[:3, 3]).reshape(n, 3)
            rot = (rot.reshape(-1, 3) @ f[:3, :3]).reshape(n, 3, 3)  # joint frame (origin at the anchor)
            axis_w = (rot.reshape(-1, 3) @ axis).reshape(n, 3)  # [N, 3]
            anchors.append(org)
            axes.append(axis_w)
            ang = qpos[:, adr] - qpos0[adr]  # [N]
            if kind == _HINGE:  # Rodrigues: R (I + sin K + (1 - cos) K^2)
                rk = (rot.reshape(-1, 3) @ k).reshape(n, 3, 3)
                rk2 = (rot.reshape(-1, 3) @ k2).reshape(n, 3, 3)
                rot = rot + np.sin(ang)[:, None, None] * rk + (1.0 - np.cos(ang))[:, None, None] * rk2
            else:
                org = org + axis_w * ang[:, None]
        sf = self._site_fixed
        p = org + (rot.reshape(-1, 3) @ sf[:3, 3]).reshape(n, 3)  # [N, 3]
        rot = (rot.reshape(-1, 3) @ sf[:3, :3]).reshape(n, 3, 3)
        jac = np.zeros((n, 6, len(self.arm)))  # [N, 6, A]
        for (_, kind, *_rest), c, anchor, axis_w in zip(self._steps, self._cols, anchors, axes, strict=True):
            if c is None:
                continue
            if kind == _HINGE:
                jac[:, :3, c] = np.cross(axis_w, p - anchor)
                jac[:, 3:, c] = axis_w
            else:
                jac[:, :3, c] = axis_w
        return p, quat_from_mat(rot), jac

    # ------------------------------------------------------------------------------------- solves
    def solve(self, qpos: np.ndarray, target_pos: np.ndarray, target_quat: np.ndarray) -> np.ndarray:
        """Arm joint values [N, A] reaching EE poses (pos [N, 3], quat [N, 4] w-first) from ``qpos`` [N, nq]."""
        from dexforge.utils.quat import quat_error

        s = self.settings
        q = np.array(qpos, dtype=float, copy=True)  # [N, nq]
        qa = np.clip(q[:, self.arm_qadr], self.lo, self.hi)  # [N, A]
        w = np.array([1.0, 1.0, 1.0, s.rot_weight, s.rot_weight, s.rot_weight])  # [6]
        eye = (s.damping**2) * np.eye(6)
        for _ in range(s.iterations):
            q[:, self.arm_qadr] = qa
            p, quat, jac = self.forward(q)
            err = np.concatenate([target_pos - p, quat_error(target_quat, quat)], -1) * w  # [N, 6]
            jw = jac * w[None, :, None]  # [N, 6, A]
            jjt = jw @ np.swapaxes(jw, 1, 2) + eye  # [N, 6, 6]
            dq = (np.swapaxes(jw, 1, 2) @ np.linalg.solve(jjt, err[..., None]))[..., 0]  # [N, A]
            big = np.abs(dq).max(-1, keepdims=True)  # [N, 1]
            dq = dq * np.minimum(1.0, s.max_step / np.maximum(big, 1e-12))
            qa = np.clip(qa + dq, self.lo, self.hi)
        return qa

    def solve_delta(self, qpos: np.ndarray, pose: np.ndarray, dpos: np.ndarray, drot: np.ndarray) -> np.ndarray:
        """Arm joint values [N, A] for the current EE ``pose`` [N, 7] moved by world-frame ``dpos`` [N, 3] (m)
        and axis-angle ``drot`` [N, 3] (rad)."""
        return self.solve(qpos, *delta_pose_target(pose, dpos, drot))


def _homog(pos, quat) -> np.ndarray:
    """4x4 transform of a translation ``pos`` [3] and an optional rotation ``quat`` [4] (w-first)."""
    from dexforge.utils.quat import quat_to_mat

    t = np.eye(4)
    if quat is not None:
        t[:3, :3] = quat_to_mat(np.asarray(quat, dtype=float))
    t[:3, 3] = pos
    return t


DeltaPoseIK = BatchedDeltaPoseIK
"""The ``ee_delta`` action type's IK (:class:`~dexforge.sim.batch.BatchSim` imports this name)."""
