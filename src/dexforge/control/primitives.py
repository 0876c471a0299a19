"""Parameterised manipulation primitives: the policy prior of RL stages (CoDex-style primitive + PPO residual).

A primitive maps the batched sim state to absolute joint position targets ``[N, J]`` every control step;
an RL stage's action is a bounded residual added to those targets (zero residual = the primitive alone).
Primitives are built per stage from its atomic action (:func:`primitive_for`):

* ``approach`` -- palm moves on a straight line (position + orientation slerp) to the stage target pose;
* ``grasp``    -- grasp synergy: hand joints close from the start posture toward a closing posture computed
  from the kinematics (each finger joint driven to the end of its range that brings the fingertips toward
  the object), thumb included; the arm holds;
* ``lift``     -- the palm rises straight up while the fingers keep squeezing;
* ``move`` / ``place`` / ``push`` -- the palm translates so the object goes over its destination;
* ``open`` / ``close`` -- the palm follows the handle's arc about the hinge axis (``data.xaxis/xanchor`` of
  the joint) or the drawer's slide axis while the fingers keep squeezing;
* ``release`` -- the hand opens to its start-of-task posture; ``press`` -- the index fingertip is driven
  onto the activation site; ``rotate`` -- the palm turns about its normal while squeezing.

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
from dexforge.utils.quat import quat_from_axis_angle_batch as _axis_angle_quat
from dexforge.utils.quat import quat_mul
from dexforge.utils.quat import quat_rotate as _rotate
from dexforge.utils.quat import quat_slerp as _slerp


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


class Approach(Primitive):
    """Palm motion (slerped orientation) from the start pose to a goal pose (pos [N, 3], quat [N, 4]):
    :meth:`set_goal`, or ``goal_fn(sim, ids) -> (pos [n, 3], quat [n, 4])`` evaluated at each episode start.

    With ``standoff`` > 0 the palm first goes (in 60 % of the motion time) to the pre-grasp point
    ``standoff`` m back along the goal's palm normal, then straight in along the normal.
    """

    uses_arm = True

    def __init__(self, sim, cfg=None, *, goal_fn=None, standoff: float = 0.0):
        super().__init__(sim, cfg)
        self.goal_fn = goal_fn
        self.standoff = float(standoff)
        self.goal_pos = self.sim.palm_pos.copy()
        self.goal_quat = self.sim.palm_quat.copy()

    def set_goal(self, pos: np.ndarray, quat: np.ndarray, ids: np.ndarray) -> None:
        self.goal_pos[ids], self.goal_quat[ids] = pos, quat

    def _reset(self, ids):
        if self.goal_fn is not None:
            self.set_goal(*self.goal_fn(self.sim, ids), ids)

    def _targets(self):
        u = self._ramp(self.cfg.move_steps)
        p0, q0 = self.start_palm[:, :3], self.start_palm[:, 3:]
        if self.standoff <= 0:
            pos = p0 + u[:, None] * (self.goal_pos - p0)
            return self._palm_track(self.start_q.copy(), pos, _slerp(q0, self.goal_quat, u))
        normal = _rotate(self.goal_quat, np.tile([0.0, 0.0, 1.0], (len(u), 1)))  # [N, 3] palm normal
        pre = self.goal_pos - self.standoff * normal
        u1 = np.clip(u / 0.6, 0.0, 1.0)
        u2 = np.clip((u - 0.6) / 0.4, 0.0, 1.0)[:, None]
        pos = np.where(u2 > 0, pre + u2 * (self.goal_pos - pre), p0 + u1[:, None] * (pre - p0))
        return self._palm_track(self.start_q.copy(), pos, _slerp(q0, self.goal_quat, u1))


def closing_posture(sim, obj_point: np.ndarray, closure: float, still: tuple[str, ...] = ()) -> np.ndarray:
    """Hand joint targets [N, J] closing toward ``obj_point`` [N, 3]: each non-wrist hand joint goes to the end
    of its range that moves the fingertips (summed distance) toward the point, ``closure`` of the way; joints
    whose name ends with one of ``still`` keep their current target."""
    model = sim.model
    d = mujoco.MjData(model)
    lay = sim.layout
    hand = np.setdiff1d(np.asarray(lay.groups.get("hand", []), dtype=np.int64),
                        np.asarray(lay.groups.get("wrist", []), dtype=np.int64))
    state = sim.get_state()
    tips = lay.fingertip_site_ids
    out = sim.robot_qpos_target.copy()
    rng = lay.joint_range
    sig = mujoco.mjtState.mjSTATE_INTEGRATION
    for w in range(sim.num_envs):
        mujoco.mj_setState(model, d, state[w], sig)
        mujoco.mj_kinematics(model, d)
        base = np.linalg.norm(d.site_xpos[tips] - obj_point[w], axis=-1).sum()
        for j in hand:
            if still and model.joint(int(lay.joint_ids[j])).name.endswith(tuple(still)):
                continue
            a = lay.qpos_adr[j]
            q0 = d.qpos[a]
            d.qpos[a] = q0 + 0.05
            mujoco.mj_kinematics(model, d)
            grad = np.linalg.norm(d.site_xpos[tips] - obj_point[w], axis=-1).sum() - base
            d.qpos[a] = q0
            lo, hi = rng[j]
            if abs(grad) < 1e-4:
                continue
            end = lo if grad > 0 else hi
            out[w, j] = q0 + closure * (end - q0)
        mujoco.mj_kinematics(model, d)
    return out


class Grasp(Primitive):
    """Grasp synergy: hand joints close from the start posture toward :func:`closing_posture` around the
    object point ``point_fn(sim) -> [N, 3]``; the arm holds."""

    def __init__(self, sim, point_fn, cfg=None):
        super().__init__(sim, cfg)
        self.point_fn = point_fn
        self.closed = sim.robot_qpos_target.copy()
        lay = sim.layout
        self.thumb = np.array([sim.model.joint(int(lay.joint_ids[j])).name.rsplit("/", 1)[-1].startswith("TH")
                               for j in self.hand])  # [H] thumb joints among the synergy's joints

    def _reset(self, ids):
        full = closing_posture(self.sim, self.point_fn(self.sim), self.cfg.closure, self.cfg.still_joints)
        tc = self.cfg.thumb_closure
        if tc is not None and self.cfg.closure > 0:  # the thumb goes tc / closure of the fingers' way
            th = self.hand[self.thumb]
            q0 = self.sim.robot_qpos_target[:, th]
            full[:, th] = q0 + (tc / self.cfg.closure) * (full[:, th] - q0)
        self.closed[ids] = full[ids]

    def _targets(self):
        cs, lead = max(self.cfg.close_steps, 1), self.cfg.thumb_lead
        u_th = np.clip((self.t + 1) / cs, 0.0, 1.0)[:, None]  # [N, 1]
        u_f = np.clip((self.t + 1 - lead) / cs, 0.0, 1.0)[:, None]
        u = np.where(self.thumb[None], u_th, u_f) if lead > 0 else u_f  # [N, H]
        out = self.start_q.copy()
        out[:, self.hand] = self.start_q[:, self.hand] + u * (self.closed[:, self.hand] - self.start_q[:, self.hand])
        return out


def squeeze_posture(sim, q: np.ndarray, amount: float) -> np.ndarray:
    """Joint targets [N, J] that tighten the grip of posture ``q`` [N, J]: every closed-ish joint (more than
    0.05 rad from its range centre) moves ``amount`` rad further from the centre (toward where it went),
    within its range; the other joints keep ``q``."""
    lay = sim.layout
    lo, hi = lay.joint_range[:, 0], lay.joint_range[:, 1]  # [J]
    limited = np.isfinite(lo) & np.isfinite(hi)  # [J] unlimited joints keep q
    mid = np.where(limited, 0.5 * (lo + hi), 0.0)
    closed = limited & (np.abs(q - mid) > 0.05)  # [N, J]
    return np.clip(q + amount * np.sign(q - mid) * closed, lo, hi)


class _Squeeze(Primitive):
    """Palm-space motion while the hand keeps (and tightens) its start grip.

    With ``point_fn(sim) -> [N, 3]`` (the held object's point) the grasp synergy continues: hand targets
    ramp toward :func:`closing_posture` around that point; without it every closed-ish joint moves
    ``squeeze`` rad further from its range centre.
    """

    uses_arm = True
    squeeze = 0.15
    point_fn = None

    def _reset(self, ids):
        if self.point_fn is not None:
            if not hasattr(self, "closed"):
                self.closed = self.sim.robot_qpos_target.copy()
            self.closed[ids] = closing_posture(self.sim, self.point_fn(self.sim), self.cfg.closure)[ids]

    def _hand(self, out):
        if self.point_fn is not None:
            u = self._ramp(self.cfg.close_steps)[:, None]
            h = self.hand
            out[:, h] = self.start_q[:, h] + u * (self.closed[:, h] - self.start_q[:, h])
            return out
        out[:, self.hand] = squeeze_posture(self.sim, self.start_q, self.squeeze)[:, self.hand]
        return out

    def palm_goal(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.start_palm[:, :3], self.start_palm[:, 3:]

    def _targets(self):
        u = self._ramp(self.cfg.move_steps)
        pos, quat = self.palm_goal(u)
        return self._hand(self._palm_track(self.start_q.copy(), pos, quat))


class Lift(_Squeeze):
    """The palm rises ``height`` m straight up while squeezing."""

    def __init__(self, sim, height: float | None = None, cfg=None, *, point_fn=None, squeeze: float | None = None):
        super().__init__(sim, cfg)
        self.point_fn = point_fn
        if squeeze is not None:
            self.squeeze = float(squeeze)
        self.height = self.cfg.lift_height if height is None else float(height)

    def palm_goal(self, u):
        return self.start_palm[:, :3] + np.array([0.0, 0.0, self.height]) * u[:, None], self.start_palm[:, 3:]


class Translate(_Squeeze):
    """The palm translates by ``offset_fn(sim) -> [N, 3]`` (evaluated at episode start) while squeezing."""

    def __init__(self, sim, offset_fn, cfg=None, *, point_fn=None):
        super().__init__(sim, cfg)
        self.point_fn = point_fn
        self.offset_fn = offset_fn
        self.offset = np.zeros((sim.num_envs, 3))

    def _reset(self, ids):
        super()._reset(ids)
        self.offset[ids] = self.offset_fn(self.sim)[ids]

    def palm_goal(self, u):
        return self.start_palm[:, :3] + self.offset * u[:, None], self.start_palm[:, 3:]


class Articulate(_Squeeze):
    """The palm follows the articulated joint's motion: the arc about a hinge axis through its anchor or the
    slide axis, by ``amount`` (rad or m, signed toward the goal) while squeezing."""

    def __init__(self, sim, obj: str, joint: str, amount: float | None = None, cfg=None, turn: float = 1.0, *,
                 point_fn=None, goal_q: float | None = None):
        super().__init__(sim, cfg)
        if (amount is None) == (goal_q is None):
            raise ValueError("give exactly one of amount (relative travel) or goal_q (absolute joint value)")
        self.point_fn = point_fn
        self.obj, self.joint, self.goal_q = obj, joint, goal_q
        self.travel = np.full(sim.num_envs, 0.0 if amount is None else float(amount))  # [N] per-episode travel
        model = sim.model
        jl = sim.layout.objects[obj].joints[joint]
        self.jid = int(np.flatnonzero(model.jnt_qposadr == jl.qpos_adr)[0])
        self.hinge = model.jnt_type[self.jid] == mujoco.mjtJoint.mjJNT_HINGE
        self.turn = turn
        n = sim.num_envs
        self.axis = np.zeros((n, 3))
        self.anchor = np.zeros((n, 3))

    def _reset(self, ids):
        super()._reset(ids)
        if self.goal_q is not None:
            self.travel[ids] = self.goal_q - self.sim.joint_qpos(self.obj, self.joint)[ids]
        for w in ids:
            d = self.sim.world_data(int(w))
            self.axis[w] = d.xaxis[self.jid]
            self.anchor[w] = d.xanchor[self.jid]

    def palm_goal(self, u):
        p0, q0 = self.start_palm[:, :3], self.start_palm[:, 3:]
        if not self.hinge:
            return p0 + self.axis * (self.travel * u)[:, None], q0
        r = _axis_angle_quat(self.axis, self.travel * u)
        turn = _axis_angle_quat(self.axis, self.turn * self.travel * u)  # the wrist turns less than the door
        return self.anchor + _rotate(r, p0 - self.anchor), quat_mul(turn, q0)


class Release(Primitive):
    """The hand opens back to ``open_q`` [J] (the scene's initial hand posture); the arm holds."""

    def __init__(self, sim, open_q: np.ndarray, cfg=None):
        super().__init__(sim, cfg)
        self.open_q = np.asarray(open_q, dtype=float)

    def _targets(self):
        u = self._ramp(self.cfg.close_steps)[:, None]
        out = self.start_q.copy()
        out[:, self.hand] = self.start_q[:, self.hand] + u * (self.open_q[None, self.hand] - self.start_q[:, self.hand])
        return out


class Rotate(_Squeeze):
    """The palm turns by ``angle`` rad while squeezing: about its own normal (``tilt=False``), or, to tilt a held
    object (pour), about a horizontal axis: the palm normal's horizontal direction when the palm faces sideways
    (|normal_z| < 0.7), else the world x axis."""

    def __init__(self, sim, angle: float, cfg=None, *, point_fn=None, tilt: bool = False,
                 squeeze: float | None = None):
        super().__init__(sim, cfg)
        self.point_fn = point_fn
        if squeeze is not None:
            self.squeeze = float(squeeze)
        self.angle = float(angle)
        self.tilt = bool(tilt)

    def axis(self, q0: np.ndarray) -> np.ndarray:
        """Rotation axes [N, 3] (world) for start palm orientations ``q0`` [N, 4]."""
        normal = _rotate(q0, np.tile([0.0, 0.0, 1.0], (len(q0), 1)))  # [N, 3]
        if not self.tilt:
            return normal
        flat = normal.copy()
        flat[:, 2] = 0.0
        side = np.abs(normal[:, 2]) < 0.7
        x = np.tile([1.0, 0.0, 0.0], (len(q0), 1))
        out = np.where(side[:, None], flat, x)
        return out / np.linalg.norm(out, axis=-1, keepdims=True)

    def palm_goal(self, u):
        q0 = self.start_palm[:, 3:]
        return self.start_palm[:, :3], quat_mul(_axis_angle_quat(self.axis(q0), self.angle * u), q0)


class Press(Primitive):
    """The palm moves so the index fingertip reaches ``point_fn(sim)`` [N, 3], then ``depth`` m past it.

    With ``dir_fn(sim) -> [N, 3]`` (the button's unit actuation direction) the fingertip first goes to
    ``lead`` m before the button along that direction (60 % of the motion), then presses straight along it;
    without it the fingertip moves on the straight line from where it starts (and overshoots along that line).
    """

    uses_arm = True

    def __init__(self, sim, point_fn, cfg=None, *, depth: float = 0.01, dir_fn=None, lead: float = 0.02):
        super().__init__(sim, cfg)
        self.point_fn, self.dir_fn = point_fn, dir_fn
        self.depth, self.lead = float(depth), float(lead)
        n = sim.num_envs
        self.offset = np.zeros((n, 3))  # [N, 3] palm travel to the end of the press
        self.pre = np.zeros((n, 3))  # [N, 3] palm travel to the point before the button (dir_fn only)

    def _reset(self, ids):
        tip = self.sim.fingertip_pos[:, min(1, len(self.sim.fingers) - 1)]  # [N, 3] index fingertip
        goal = self.point_fn(self.sim)  # [N, 3]
        d = goal - tip
        if self.dir_fn is None:
            self.offset[ids] = (d + self.depth * d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9))[ids]
            return
        a = self.dir_fn(self.sim)  # [N, 3]
        self.pre[ids] = (d - self.lead * a)[ids]
        self.offset[ids] = (d + self.depth * a)[ids]

    def _targets(self):
        u = self._ramp(self.cfg.move_steps)  # [N]
        if self.dir_fn is None:
            off = self.offset * u[:, None]
        else:
            a = np.clip(u / 0.6, 0.0, 1.0)[:, None]
            b = np.clip((u - 0.6) / 0.4, 0.0, 1.0)[:, None]
            off = np.where(b > 0, self.pre + b * (self.offset - self.pre), a * self.pre)
        return self._palm_track(self.start_q.copy(), self.start_palm[:, :3] + off, self.start_palm[:, 3:])


class Sweep(Primitive):
    """Push a free object along the table with the fingertips: palm down, fingers pointing toward the
    destination, the fingertips go above a point ``gap`` m behind the object (opposite its destination), down
    to ``tip_height`` of the object's height, then the palm moves straight toward the destination by the
    object's distance to it (the hand joints hold their start targets).

    ``box_fn(sim) -> (centre [N, 3], extents [N, 3])``: the object's world bounding box; ``dest_fn(sim) ->
    [N, 3]``: where its centre should go. Phases (fractions of ``steps``): ``0-0.35`` to above the behind
    point, ``0.35-0.5`` down, ``0.5-1`` the push.
    """

    uses_arm = True

    def __init__(self, sim, box_fn, dest_fn, cfg=None, *, steps: int = 180, gap: float = 0.03,
                 clearance: float = 0.08, tip_height: float = 0.6):
        super().__init__(sim, cfg)
        self.box_fn, self.dest_fn = box_fn, dest_fn
        self.steps, self.gap, self.clearance, self.tip_height = int(steps), float(gap), float(clearance), float(tip_height)
        n = sim.num_envs
        self.way = np.zeros((n, 3, 3))  # [N, 3 waypoints (above, behind, end), 3]
        self.quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))  # [N, 4] palm orientation of the push

    def _reset(self, ids):
        from dexforge.control.targets import approach_frame
        from dexforge.utils.quat import quat_to_mat

        sim = self.sim
        fdir, _ = finger_frame(sim)
        psi = -np.arctan2(fdir[1], fdir[0])  # yaw of the palm frame that maps the fingers onto its x axis
        rz = np.array([[np.cos(psi), -np.sin(psi), 0.0], [np.sin(psi), np.cos(psi), 0.0], [0.0, 0.0, 1.0]])
        (obj, ext), dest = self.box_fn(sim), self.dest_fn(sim)  # [N, 3] x 3
        tips = sim.fingertip_pos[:, 1:].mean(1)  # [N, 3] non-thumb fingertips
        for w in np.asarray(ids, dtype=np.int64):
            d = dest[w] - obj[w]
            d[2] = 0.0
            dist = float(np.linalg.norm(d))
            dh = d / dist if dist > 1e-6 else np.array([1.0, 0.0, 0.0])
            rot = approach_frame(np.array([0.0, 0.0, -1.0]), dh) @ rz  # palm down, fingers along dh
            now = quat_to_mat(sim.palm_quat[w])
            tip_local = now.T @ (tips[w] - sim.palm_pos[w])  # fingertips in the palm frame (posture held)
            half = 0.5 * float(np.abs(dh) @ ext[w])  # half extent along the push
            tip_goal = obj[w] - dh * (half + self.gap)
            tip_goal[2] = obj[w, 2] + (self.tip_height - 0.5) * ext[w, 2]
            behind = tip_goal - rot @ tip_local
            self.way[w] = [behind + np.array([0.0, 0.0, self.clearance]), behind, behind + dh * (dist + self.gap)]
            q = np.zeros(4)
            mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot).reshape(9))
            self.quat[w] = q / np.linalg.norm(q)

    def _targets(self):
        u = np.clip((self.t + 1) / max(self.steps, 1), 0.0, 1.0)  # [N]
        p0, q0 = self.start_palm[:, :3], self.start_palm[:, 3:]
        a = np.clip(u / 0.35, 0.0, 1.0)[:, None]
        b = np.clip((u - 0.35) / 0.15, 0.0, 1.0)[:, None]
        c = np.clip((u - 0.5) / 0.5, 0.0, 1.0)[:, None]
        above, behind, end = self.way[:, 0], self.way[:, 1], self.way[:, 2]
        pos = np.where(c > 0, behind + c * (end - behind),
                       np.where(b > 0, above + b * (behind - above), p0 + a * (above - p0)))
        return self._palm_track(self.start_q.copy(), pos, _slerp(q0, self.quat, a[:, 0]))


class Sequence(Primitive):
    """Primitives run one after another on a fixed time schedule (``steps`` each): the whole-task prior of the
    ``no_subgoal`` mode, which has no subgoal success to switch on."""

    uses_arm = True

    def __init__(self, sim, parts: list[Primitive], steps: list[int], cfg=None):
        super().__init__(sim, cfg)
        self.parts = parts
        self.bounds = np.cumsum(steps)
        self.phase = np.zeros(sim.num_envs, dtype=np.int64)

    def _reset(self, ids):
        self.phase[ids] = 0
        self.parts[0].reset(ids)

    def _targets(self):
        want = np.minimum(np.searchsorted(self.bounds, self.t, side="right"), len(self.parts) - 1)
        switch = np.flatnonzero(want != self.phase)
        for w in switch:
            self.phase[w] = want[w]
            self.parts[int(want[w])].reset(np.array([w]))
        out = np.zeros((self.sim.num_envs, self.sim.layout.num_joints))
        for k, p in enumerate(self.parts):
            rows = self.phase == k
            if rows.any():
                out[rows] = p.targets()[rows]
            else:
                p.t += 1
        return out


# ------------------------------------------------------------------------------------------- grasp poses


FINGERS_TO_HINGE = -1.0
"""+1: grasp door handles with the fingers pointing toward the hinge; -1: away from it (default: on the
generated cabinet the arc then reached 1.21-1.44 rad vs 0.71-1.15 rad toward the hinge, docs/policy.md)."""


FREE_REACH = 0.4
"""Free objects: the object point sits this fraction of the finger length along the fingers from the palm
site, over the proximal phalanges (a power grasp: the fingers wrap around the object instead of pushing it
with their tips; 0.6 tipped the bottle, docs/policy.md)."""
FREE_GAP = -0.02
"""Free objects: metres between the object's surface (half its extent along the palm normal) and the palm
site (negative: the palm ends against the object, so finger forces push it onto the palm, not away)."""
FREE_MIN_PALM_Z = 0.06
"""Metres above the table top under which a top-down grasp pose of a free object is raised: on objects lower
than ~7 cm (a 5 cm block) the pose put the palm at 4 cm, the thumb and fingertips pressed on the table and the
final line stalled 20 degrees off the goal orientation (approach 0/8 on ``ur10e_shadow``; at 6 cm 2/2, exact)."""
FREE_GAP_TOP = -0.01
""":data:`FREE_GAP` of top grasps (palm normal within 45 deg of vertical): -0.02 pressed the apple enough to
fail the approach (0/8 in the bench)."""
FREE_THUMB_SHIFT = 0.03
"""Free objects: metres the palm moves away from its thumb side (palm -x), so the thumb opposes the
object's body instead of its edge (on the bottle: the thumb on the body, not on the shoulder)."""
FREE_GRASP = {"thumb_lead": 10, "still_joints": ("LFJ4",), "close_steps": 40, "thumb_closure": 0.65}
""":class:`PrimitiveConfig` settings of free-object grasps (the priors apply them; door handles keep the
all-at-once synergy that the cabinet chain was measured with). Measured on randomized worlds (1.5 cm / 0.15 rad
object noise, 0.015 rad robot noise, docs/policy.md): ``close_steps`` 40 (2 s, thumb 10 steps ahead) instead of
25 (thumb 15 ahead): the faster closing knocked the bottle over or pushed it away in 8 of 16 worlds and lost the
apple in 9 of 16. ``thumb_closure`` 0.65: with the thumb closing as far as the fingers it pushed the bottle off
the palm (6.5 vs 5.3 cm out, leaning 13-15 deg, thumb 17 N vs fingers 6 N) and the bottle tipped out of the
frozen hand at the lift (bottle chain 16/32); at 0.65 27/32 (0.5: 19/32)."""


def _initial_palm_frame(sim) -> tuple[mujoco.MjData, np.ndarray]:
    """Kinematics of the scene's initial posture: the MjData and the palm site's rotation [3, 3]."""
    d = mujoco.MjData(sim.model)
    lay = sim.layout
    d.qpos[:] = sim.model.qpos0
    d.qpos[lay.qpos_adr] = lay.init_qpos[lay.qpos_adr]
    mujoco.mj_kinematics(sim.model, d)
    return d, d.site_xmat[lay.palm_site_id].reshape(3, 3)


def thumb_dir(sim) -> np.ndarray:
    """Unit thumb-tip direction [3] in the palm frame at the scene's initial posture, projected onto the palm
    plane (the side of the palm the thumb is on)."""
    lay = sim.layout
    d, rot = _initial_palm_frame(sim)
    v = (d.site_xpos[lay.fingertip_site_ids[0]] - d.site_xpos[lay.palm_site_id]) @ rot
    v[2] = 0.0
    return v / max(np.linalg.norm(v), 1e-9)


def finger_frame(sim) -> tuple[np.ndarray, float]:
    """Unit finger direction [3] in the palm frame (mean non-thumb fingertip at the scene's initial posture,
    projected onto the palm plane) and the mean fingertip distance from the palm site (m)."""
    lay = sim.layout
    d, rot = _initial_palm_frame(sim)
    tips = (d.site_xpos[lay.fingertip_site_ids[1:]] - d.site_xpos[lay.palm_site_id]) @ rot  # [F-1, 3]
    v = tips.mean(0)
    v[2] = 0.0
    return v / np.linalg.norm(v), float(np.linalg.norm(tips, axis=-1).mean())


def extent_along(model, data, geom_ids: np.ndarray, n: np.ndarray) -> tuple[float, float]:
    """(min, max) of the geoms' points projected on the unit direction ``n`` [3] (world): exact support of
    spheres, capsules, cylinders, boxes and meshes (its vertices); other types use their bounding box."""
    G = mujoco.mjtGeom
    lo, hi = np.inf, -np.inf
    for g in np.asarray(geom_ids, dtype=int):
        c = data.geom_xpos[g] @ n
        rot = data.geom_xmat[g].reshape(3, 3)
        ln = rot.T @ n  # [3] direction in the geom frame
        t, sz = model.geom_type[g], model.geom_size[g]
        if t == G.mjGEOM_SPHERE:
            h = sz[0]
        elif t in (G.mjGEOM_CAPSULE, G.mjGEOM_CYLINDER):
            ax = abs(ln[2])
            rad = sz[0] * (1.0 if t == G.mjGEOM_CAPSULE else np.sqrt(max(0.0, 1 - ax * ax)))
            h = sz[1] * ax + rad
        elif t == G.mjGEOM_BOX:
            h = float(np.abs(sz * ln).sum())
        elif t == G.mjGEOM_MESH and model.geom_dataid[g] >= 0:
            m = model.geom_dataid[g]
            v = model.mesh_vert[model.mesh_vertadr[m] : model.mesh_vertadr[m] + model.mesh_vertnum[m]]  # [V, 3]
            p = v @ ln
            lo, hi = min(lo, c + float(p.min())), max(hi, c + float(p.max()))
            continue
        else:
            h = float(np.abs(model.geom_aabb[g, 3:] * ln).sum())
        lo, hi = min(lo, c - h), max(hi, c + h)
    return float(lo), float(hi)


def grasp_pose(sim, world: int, target: dict, *, standoff: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Palm pose (pos [3], quat [4]) that puts the target's object point at the middle of the fingers, a
    finger's thickness out of the palm, ``standoff`` m further back along the palm normal (a pre-grasp).

    Handles of hinged doors: the palm faces the door (normal into it), fingers along the door away from its
    hinge side (:data:`FINGERS_TO_HINGE`), wrapping the bar. Drawer (slide) handles: the palm faces the front,
    fingers pointing **down** across the horizontal bar, the palm above it. The old rule (fingers away from the
    slide's anchor, which lies below the handle) put the ``franka_leap`` palm 10 cm under the handle, 3 cm
    above the table (every IK solution collided: "open the drawer" ``ik_failed``), and laid the
    ``ur10e_shadow`` fingers along the bar (the pull lost the handle: 0/64). Free objects: the orientation of the target's ``approach``.
    """
    from dexforge.control.targets import approach_frame, pose_variant, resolve_target_pose
    from dexforge.utils.quat import quat_to_mat

    data = sim.world_data(world)
    fdir, flen = finger_frame(sim)
    tgt = {k: v for k, v in target.items() if k != "offset"}
    centre, quat = resolve_target_pose(sim.scene, data, tgt)
    rot = quat_to_mat(quat)
    reach = 0.6 * flen
    depth, shift = 0.035, 0.0
    obj = sim.layout.objects.get(str(target.get("object")))
    if target.get("handle") not in (None, False) and obj is not None:
        jl = next(iter(j for j in obj.joints.values() if j.handle_body_id is not None))
        door = data.xmat[sim.model.body_parentid[jl.handle_body_id]].reshape(3, 3)
        hand_to_door = data.xpos[sim.model.body_parentid[jl.handle_body_id]] - centre
        normal = -door[:, 0]  # boards face their body's -x: the normal into the door is +x of the door
        normal = -normal if normal @ hand_to_door < 0 else normal
        jid = int(np.flatnonzero(sim.model.jnt_qposadr == jl.qpos_adr)[0])
        toward_hinge = data.xanchor[jid] - centre
        toward_hinge -= (toward_hinge @ normal) * normal
        frames = [approach_frame(normal, np.array([0.0, 0.0, z])) for z in (1.0, -1.0)]
        slide = sim.model.jnt_type[jid] == mujoco.mjtJoint.mjJNT_SLIDE
        if slide:  # fingers down across the bar: the palm above it (both robots' hands)
            side = np.cross(np.array([0.0, 0.0, 1.0]), normal)
            frames += [approach_frame(normal, s * side) for s in (1.0, -1.0)] if np.linalg.norm(side) > 1e-6 else []
            rot = min(frames, key=lambda r: float((r @ fdir)[2]))
        else:
            for rot in frames:
                if (rot @ fdir) @ toward_hinge * FINGERS_TO_HINGE > 0 or np.linalg.norm(toward_hinge) < 1e-6:
                    break
        rot = pose_variant(rot, float(target.get("yaw", 0.0)), float(target.get("pitch", 0.0)))
    else:
        if "quat" not in target and abs(rot[2, 2]) < 0.3 and abs((rot @ fdir)[2]) > 0.5:
            # side grasp whose fingers would point up or down (LEAP: fingers along the palm x axis): turn them
            # horizontal, around the standing object, with the thumb up (thumb down hit the table)
            thumb = thumb_dir(sim)
            turns = [rot @ np.array([[np.cos(y), -np.sin(y), 0.0], [np.sin(y), np.cos(y), 0.0], [0.0, 0.0, 1.0]])
                     for y in (np.pi / 2, -np.pi / 2)]
            rot = max(turns, key=lambda r: float((r @ thumb)[2]))
        size = 0.03
        if obj is not None and obj.geom_ids.size:
            from dexforge.control.targets import geoms_aabb

            lo, hi = geoms_aabb(sim.model, data, obj.geom_ids)
            centre = (lo + hi) / 2
            a, b = extent_along(sim.model, data, obj.geom_ids, rot[:, 2])
            size = 0.5 * (b - a)
            centre = centre + (0.5 * (a + b) - centre @ rot[:, 2]) * rot[:, 2]  # centred along the normal
        depth = size + (FREE_GAP_TOP if abs(rot[2, 2]) > 0.7 else FREE_GAP)
        reach = FREE_REACH * flen
        shift = FREE_THUMB_SHIFT
    grip = rot @ np.array([fdir[0] * reach, fdir[1] * reach, depth])
    pos = centre - grip - standoff * rot[:, 2]
    pos = pos - shift * rot[:, 0]
    if target.get("handle") in (None, False) and rot[2, 2] < -0.7:  # top-down on a free object: table clearance
        floor = float(getattr(sim.scene, "table_top_z", 0.0)) + FREE_MIN_PALM_Z + standoff * float(-rot[2, 2])
        pos[2] = max(pos[2], floor)
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, rot.reshape(9))
    return pos, q / np.linalg.norm(q)
