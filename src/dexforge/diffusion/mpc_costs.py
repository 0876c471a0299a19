"""Task costs of the pen and block MPPI demonstrators (:mod:`dexforge.diffusion.mpc_expert`), on batched
rolled-out states: per-step terms (orientation error to the goal, position hinge, drop, velocity, the env's
own success test) and :func:`sequence_cost`, their weighted sum over a sampled action sequence."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dexforge.utils.quat import quat_to_mat as _quat_to_mat

if TYPE_CHECKING:
    from dexforge.diffusion.mpc_expert import MPCConfig


# --------------------------------------------------------------------------------------------- rotations


def _axis_rot(axis: int, ang: np.ndarray) -> np.ndarray:
    """[...] angles -> [..., 3, 3] rotations about the x (0), y (1) or z (2) axis."""
    c, s = np.cos(ang), np.sin(ang)
    o, i = np.zeros_like(ang), np.ones_like(ang)
    if axis == 0:
        rows = [[i, o, o], [o, c, -s], [o, s, c]]
    elif axis == 1:
        rows = [[c, o, s], [o, i, o], [-s, o, c]]
    else:
        rows = [[c, -s, o], [s, c, o], [o, o, i]]
    return np.stack([np.stack(r, -1) for r in rows], -2)


# --------------------------------------------------------------------------------------------- task costs
def _hinge(err: np.ndarray, margin: float) -> np.ndarray:
    """Squared excess of |err| ([..., 3]) over ``margin`` -> [...]."""
    return np.maximum(np.linalg.norm(err, axis=-1) - margin, 0.0) ** 2


class PenCost:
    """Dense pen re-orientation cost from batched qpos: axis misalignment, distance to the goal ball, drop."""

    def __init__(self, e, cfg: MPCConfig):
        import mujoco

        u = e.unwrapped
        m = u.model
        self.cfg = cfg
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "OBJTx")
        self.qadr = int(m.jnt_qposadr[jid])  # 6 object joints: 3 slides then hinges about x, y, z
        self.vadr = int(m.jnt_dofadr[jid])
        body = u.obj_body_id
        self.body_pos = m.body_pos[body].copy()  # [3] (parent = world)
        self.body_rot = _quat_to_mat(m.body_quat[body].copy())  # [3, 3]
        top, bot = m.site_pos[u.obj_t_site_id], m.site_pos[u.obj_b_site_id]
        self.local_axis = (top - bot) / np.linalg.norm(top - bot)  # [3], the pen's axis in its body frame
        self.goal_pos = np.asarray(u.data.site_xpos[u.eps_ball_site_id], float).copy()  # [3]
        self.refresh_goal(e)

    def refresh_goal(self, e) -> None:
        """Re-read the target orientation (it lives in ``model.body_quat`` of the target body)."""
        u = e.unwrapped
        d = u.data.site_xpos[u.tar_t_site_id] - u.data.site_xpos[u.tar_b_site_id]
        self.goal_axis = d / np.linalg.norm(d)  # [3]

    def pose(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Batched pen position [..., 3] and unit axis [..., 3] from qpos [..., nq]."""
        q = qpos[..., self.qadr : self.qadr + 6]
        pos = self.body_pos + q[..., :3] @ self.body_rot.T
        rot = self.body_rot @ _axis_rot(0, q[..., 3]) @ _axis_rot(1, q[..., 4]) @ _axis_rot(2, q[..., 5])
        axis = rot @ self.local_axis  # [..., 3]
        return pos, axis

    def step_terms(self, qpos: np.ndarray, qvel: np.ndarray) -> dict[str, np.ndarray]:
        """Per-step cost terms [K, H]: orient (1 - cos), pos and pos_ahead (squared m; the latter
        extrapolated by ``lookahead`` s), drop (0/1), vel (squared rad/s)."""
        pos, axis = self.pose(qpos)
        lin = qvel[..., self.vadr : self.vadr + 3] @ self.body_rot.T  # [K, H, 3] world linear velocity
        return {
            "orient": 1.0 - axis @ self.goal_axis,
            "pos": _hinge(pos - self.goal_pos, self.cfg.pos_margin),
            "pos_ahead": _hinge(pos + self.cfg.lookahead * lin - self.goal_pos, self.cfg.pos_margin),
            "drop": (pos[..., 2] < self.cfg.drop_height).astype(float),
            "vel": np.sum(qvel[..., self.vadr + 3 : self.vadr + 6] ** 2, -1),
            # the env's own goal test: distance < 0.075 m and axis cosine > 0.95
            "success": ((np.linalg.norm(pos - self.goal_pos, axis=-1) < 0.075)
                        & (axis @ self.goal_axis > 0.95)).astype(float),
        }


class BlockCost:
    """Dense block rotate-z cost: the env's rotation distance to the goal, drift from the start, drop."""

    def __init__(self, e, cfg: MPCConfig):
        import mujoco

        u = e.unwrapped
        m = u.model
        self.cfg = cfg
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "object:joint")
        self.qadr = int(m.jnt_qposadr[jid])
        self.vadr = int(m.jnt_dofadr[jid])
        self.home = np.asarray(u.data.qpos[self.qadr : self.qadr + 3], float).copy()  # [3] start position
        self.rot_threshold = float(u.rotation_threshold)  # the env's success bar (0.1 rad)
        self.refresh_goal(e)

    def refresh_goal(self, e) -> None:
        """Re-read the goal quaternion from the env."""
        self.goal_quat = np.asarray(e.unwrapped.goal[3:7], float).copy()  # [4]

    def step_terms(self, qpos: np.ndarray, qvel: np.ndarray) -> dict[str, np.ndarray]:
        """Per-step cost terms [K, H]: orient (rad, the env's 2 acos(w) of q_obj * conj(q_goal)), pos, pos_ahead,
        drop, vel (as :meth:`PenCost.step_terms`)."""
        q = qpos[..., self.qadr : self.qadr + 7]
        quat = q[..., 3:] / np.linalg.norm(q[..., 3:], axis=-1, keepdims=True)
        w = np.clip(quat @ self.goal_quat, -1.0, 1.0)
        lin = qvel[..., self.vadr : self.vadr + 3]  # [K, H, 3] world linear velocity
        return {
            "orient": 2.0 * np.arccos(w),
            "pos": _hinge(q[..., :3] - self.home, self.cfg.pos_margin),
            "pos_ahead": _hinge(q[..., :3] + self.cfg.lookahead * lin - self.home, self.cfg.pos_margin),
            "drop": (q[..., 2] < self.cfg.drop_height).astype(float),
            "vel": np.sum(qvel[..., self.vadr + 3 : self.vadr + 6] ** 2, -1),
            "success": (2.0 * np.arccos(w) < self.rot_threshold).astype(float),
        }


def make_cost(env: str, e, cfg: MPCConfig):
    """The task cost object for ``env``."""
    return PenCost(e, cfg) if env == "pen" else BlockCost(e, cfg)


def sequence_cost(cost, qpos: np.ndarray, qvel: np.ndarray, actions: np.ndarray, prev_action: np.ndarray,
                  cfg: MPCConfig) -> np.ndarray:
    """Total cost [K] of rolled-out sequences (qpos [K, H, nq], qvel [K, H, nv], actions [K, H, A])."""
    t = cost.step_terms(qpos, qvel)
    per = cfg.w_orient * t["orient"] + cfg.w_pos * t["pos"]  # [K, H]
    final = cfg.w_orient * t["orient"][:, -1] + cfg.w_pos * t["pos_ahead"][:, -1]  # [K]
    total = per[:, :-1].sum(-1) + cfg.terminal_weight * final
    total += cfg.w_drop * t["drop"].sum(-1) + cfg.w_vel * t["vel"].sum(-1) - cfg.w_success * t["success"].sum(-1)
    da = np.diff(np.concatenate([np.broadcast_to(prev_action, actions[:, :1].shape), actions], 1), axis=1)
    total += cfg.w_smooth * np.sum(da**2, axis=(1, 2))
    return total
