"""Contact and schedule primitives: :class:`Press` (a fingertip onto a button), :class:`Sweep` (push a free
object along the table with the fingertips) and :class:`Sequence` (primitives on a fixed time schedule, the
``no_subgoal`` prior)."""

from __future__ import annotations

import mujoco
import numpy as np

from dexforge.control.grasp_pose import finger_frame
from dexforge.control.primitive_base import Primitive
from dexforge.utils.quat import quat_slerp as _slerp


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

