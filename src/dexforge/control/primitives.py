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
* ``release`` -- the hand opens to its start-of-task posture (onto a flat support: :class:`SetDown` lowers the
  object onto it first and lifts the open hand after); ``press`` -- the index fingertip is driven onto the
  activation site; ``rotate`` -- the palm turns about its normal while squeezing.

Modules: the settings, palm tracking and base class are in :mod:`~dexforge.control.primitive_base`, the grasp
poses in :mod:`~dexforge.control.grasp_pose`, press / sweep / sequence in
:mod:`~dexforge.control.primitives_contact`; this module holds the motion and grip primitives and re-exports
the others' names, so ``from dexforge.control import primitives as P`` keeps working.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dexforge.control.grasp_pose import (  # noqa: F401  (re-exported)
    FINGERS_TO_HINGE,
    FREE_GAP,
    FREE_GAP_TOP,
    FREE_GRASP,
    FREE_MIN_PALM_Z,
    FREE_REACH,
    FREE_THUMB_SHIFT,
    SIDE_UP_REACH,
    SIDE_UP_THUMB_SHIFT,
    extent_along,
    finger_frame,
    grasp_pose,
    thumb_dir,
)
from dexforge.control.primitive_base import Hold, PalmController, Primitive, PrimitiveConfig  # noqa: F401
from dexforge.control.primitives_contact import Press, Sequence, Sweep  # noqa: F401
from dexforge.utils.quat import quat_from_axis_angle_batch as _axis_angle_quat
from dexforge.utils.quat import quat_mul
from dexforge.utils.quat import quat_rotate as _rotate
from dexforge.utils.quat import quat_slerp as _slerp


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


class SetDown(Primitive):
    """Put a held object down on a support, then let go: the palm lowers by ``drop_fn(sim) -> [N]`` m (evaluated
    at the episode start, clipped to ``[0, max_drop]``) while the hand squeezes its start grip, the hand opens
    to ``open_q`` [J], then the palm rises ``rise`` m straight up with the hand open, so the fingers leave the
    object vertically. Phases (control steps): ``lower_steps`` down + 10 settling, ``cfg.close_steps`` opening
    + 10, ``lower_steps`` up.

    Opening the hand where the carry ended (7 cm above the book) dragged the block sideways off it: the thumb
    let go first and the closed fingers pushed the block 10-16 cm (stack on ``franka_leap``: release 0/8 prior
    alone; set down: 8/8, docs/actions.md)."""

    uses_arm = True

    def __init__(self, sim, open_q: np.ndarray, drop_fn, cfg=None, *, rise: float = 0.06, squeeze: float = 0.15,
                 lower_steps: int = 30, max_drop: float = 0.15):
        super().__init__(sim, cfg)
        self.open_q = np.asarray(open_q, dtype=float)
        self.drop_fn = drop_fn
        self.rise, self.squeeze, self.lower_steps, self.max_drop = float(rise), float(squeeze), int(lower_steps), float(max_drop)
        self.drop = np.zeros(sim.num_envs)  # [N] metres the palm goes down

    def _reset(self, ids):
        self.drop[ids] = np.clip(np.asarray(self.drop_fn(self.sim), dtype=float), 0.0, self.max_drop)[ids]

    def _targets(self):
        ls, cs = max(self.lower_steps, 1), max(self.cfg.close_steps, 1)
        s_open = ls + 10
        s_up = s_open + cs + 10
        down = np.clip((self.t + 1) / ls, 0.0, 1.0)  # [N]
        opening = np.clip((self.t + 1 - s_open) / cs, 0.0, 1.0)[:, None]
        up = np.clip((self.t + 1 - s_up) / ls, 0.0, 1.0)
        grip = squeeze_posture(self.sim, self.start_q, self.squeeze)
        out = self.start_q.copy()
        h = self.hand
        out[:, h] = grip[:, h] + opening * (self.open_q[None, h] - grip[:, h])
        pos = self.start_palm[:, :3].copy()
        pos[:, 2] += self.rise * up - self.drop * down
        return self._palm_track(out, pos, self.start_palm[:, 3:])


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
