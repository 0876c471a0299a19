"""CoDex's grasp-move-actuate primitive on ``franka_leap`` (CoDex A.4, Fig. 9), batched over worlds.

Per world the primitive gets a grasp candidate (hand pose in the tool frame + 16 joints + activation finger,
from ``dexforge.grasp.synthesize``), the tool's VLM-CEM goal pose, and an optional 38-D policy action
(zero = the primitive alone):

====  =================================================================================================
step  what happens
====  =================================================================================================
1     teleport: the arm is set (IK, ``control.ik.solve_pose``) so the palm is at the pre-pre-contact pose,
      ``prepre_backoff`` behind the grasp along the palm normal; fingers at the pre-grasp joints
2     pre-grasp: the palm moves to ``pregrasp_backoff`` behind the grasp, fingers at the pre-grasp joints
      ``j_pre = j_cand * fraction`` (fraction = ``pregrasp_fraction + 0.4 * a[16:32]``, clipped to [0, 1])
3     grasp pose: the palm moves to the grasp pose (+ residual ``a[32:38]``: 2 cm, 0.15 rad per unit)
4     close: fingers to ``j_cand + 0.5 * a[:16]``; the non-activation fingers squeeze ``squeeze`` rad further
5     lift: the palm rises ``lift_height``
6     move: the palm carries the tool to the goal pose (palm goal = T_goal o T_tool->palm measured after lift):
      arm joints interpolated to the goal's IK solution, then palm-space tracking at the goal
7     actuate: the activation fingertip is pushed ``press_depth`` along the grounded actuation direction
      (finger Jacobian), or, without one, its flexion joints close ``actuate_close`` rad further
====  =================================================================================================

Palm motion is tracked on the arm joints by :class:`dexforge.control.primitives.PalmController` (batched
damped least squares). :class:`Outcome` carries the paper's four criteria per world and the quantities the
RL reward (``codex_rl``) is built from. The settings (:class:`GMAConfig`), the per-world inputs
(:class:`Episode`) and outcomes (:class:`Outcome`) and the action layout are in :mod:`.codex_gma_config`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dexforge.control.primitives import PalmController, PrimitiveConfig
from dexforge.recipes.codex_clearance import palm_offset, solve_or_stay
from dexforge.recipes.codex_gma_config import (  # noqa: F401 - re-exported: callers import them from here
    ACTION_DIM,
    FINGER_GROUP,
    FINGER_JOINTS,
    IX_GRASP,
    IX_POSE,
    IX_PRE,
    OBS_DIM,
    Episode,
    GMAConfig,
    Outcome,
)
from dexforge.utils.quat import quat_conj, quat_from_axis_angle_batch, quat_mul, quat_rotate


def _state_offset(model, bit: int) -> int:
    sig = int(mujoco.mjtState.mjSTATE_INTEGRATION)
    return sum(mujoco.mj_stateSize(model, 1 << b) for b in range(bit) if sig & (1 << b))


class GraspMoveActuate:
    """Runs the primitive in all worlds of a :class:`~dexforge.sim.batch.BatchSim` at once."""

    def __init__(self, sim, tool: str, cfg: GMAConfig | None = None):
        self.sim, self.tool, self.cfg = sim, tool, cfg or GMAConfig()
        if self.cfg.press_point not in ("tip", "pad"):
            raise ValueError(f"GMAConfig.press_point must be 'tip' or 'pad', not {self.cfg.press_point!r}")
        self.built = sim.scene
        lay = sim.layout
        self.arm = np.asarray(lay.groups["arm"], dtype=np.int64)
        self.hand = np.asarray(lay.groups["hand"], dtype=np.int64)
        names = [n.split("/")[-1] for n in self.built.robot.info.joints]
        hand_names = [names[j] for j in self.hand]
        self.flex = {f: np.array([hand_names.index(j) for j in js]) for f, js in FINGER_JOINTS.items()}
        from dexforge.assets.robots.leap import JOINTS_BY_FINGER

        order = sorted(FINGER_GROUP, key=FINGER_GROUP.get)
        self.finger_cols = [np.array([hand_names.index(j) for j in JOINTS_BY_FINGER[f]]) for f in order]
        self._scratch = mujoco.MjData(sim.model)
        pads = {"thumb": "th_pad", "index": "if_pad", "middle": "mf_pad", "ring": "rf_pad"}
        self.pad_geoms = [int(sim.model.geom(f"robot/{pads[f]}").id) for f in order]  # FINGER_GROUP order
        self.palm_rel = palm_offset(self.built)
        self.ctrl = PalmController(sim, PrimitiveConfig(max_joint_step=0.06, damping=0.05))
        self._q_off = _state_offset(sim.model, 1)
        self._c_off = _state_offset(sim.model, 5)

    # --------------------------------------------------------------------------------------- helpers

    def world_palm(self, ep: Episode, a: np.ndarray, tool_pos, tool_quat):
        """Grasp palm pose in the world [N, 3], [N, 4] with the residual hand pose applied (palm frame)."""
        c = self.cfg
        rel_p, rel_q = self.palm_rel
        q_palm_obj = quat_mul(ep.hand_quat, rel_q)  # [N, 4]
        p_palm_obj = ep.hand_pos + quat_rotate(ep.hand_quat, np.broadcast_to(rel_p, ep.hand_pos.shape))
        q = quat_mul(tool_quat, q_palm_obj)
        p = tool_pos + quat_rotate(tool_quat, p_palm_obj)
        dp = quat_rotate(q, c.pose_residual_pos * a[:, 32:35])
        rv = c.pose_residual_rot * a[:, 35:38]
        ang = np.linalg.norm(rv, axis=-1)
        axis = np.where(ang[:, None] > 1e-9, rv / np.maximum(ang[:, None], 1e-12), np.array([1.0, 0, 0]))
        return p + dp, quat_mul(q, quat_from_axis_angle_batch(axis, ang))

    def _ik(self, palm_pos: np.ndarray, palm_quat: np.ndarray) -> np.ndarray:
        """Arm joints [N, A] putting each world's palm at (palm_pos [N, 3], palm_quat [N, 4]), from its
        current configuration (``control.ik.solve_pose``, joint limits respected)."""
        sim = self.sim
        lay = sim.layout
        state = sim.get_state()
        out = np.zeros((sim.num_envs, len(self.arm)))
        for i in range(sim.num_envs):
            q0 = state[i, self._q_off : self._q_off + sim.model.nq]
            out[i] = solve_or_stay(sim.model, lay, q0, palm_pos[i], palm_quat[i])[lay.qpos_adr[self.arm]]
        return out

    def _ik_path(self, p0, q0, p1, q1, k: int) -> np.ndarray:
        """Arm joints [k + 1, N, A] along the palm's straight line and slerp from (p0, q0) to (p1, q1)
        (each [N, 3] / [N, 4]): entry 0 the measured joints, each waypoint solved from the previous one."""
        from dexforge.utils.quat import quat_slerp

        sim = self.sim
        lay = sim.layout
        state = sim.get_state()
        qfull = state[:, self._q_off : self._q_off + sim.model.nq].copy()  # [N, nq]
        adr = lay.qpos_adr[self.arm]
        out = [qfull[:, adr].copy()]
        for j in range(1, k + 1):
            u = j / k
            pos = p0 + (p1 - p0) * u
            quat = quat_slerp(q0, q1, np.full(sim.num_envs, u))
            for i in range(sim.num_envs):
                qfull[i] = solve_or_stay(sim.model, lay, qfull[i], pos[i], quat[i])
            out.append(qfull[:, adr].copy())
        return np.stack(out)

    def _teleport(self, palm_pos, palm_quat, hand_targets) -> None:
        sim = self.sim
        lay = sim.layout
        state = sim.get_state()
        targets = sim.robot_qpos_target.copy()  # [N, J]
        for i in range(sim.num_envs):
            qpos = state[i, self._q_off : self._q_off + sim.model.nq]
            q = solve_or_stay(sim.model, lay, qpos, palm_pos[i], palm_quat[i])
            state[i, self._q_off + lay.qpos_adr[self.arm]] = q[lay.qpos_adr[self.arm]]
            state[i, self._q_off + lay.qpos_adr[self.hand]] = hand_targets[i]
            act = lay.actuator_ids
            state[i, self._c_off + act[self.arm]] = q[lay.qpos_adr[self.arm]]
            state[i, self._c_off + act[self.hand]] = hand_targets[i]
            targets[i, self.arm] = q[lay.qpos_adr[self.arm]]
            targets[i, self.hand] = hand_targets[i]
        sim.set_state(state)
        sim.set_joint_targets(targets)
        self.ctrl.reset(np.arange(sim.num_envs))

    def _press_delta(self, ep: Episode, tool_pos: np.ndarray, tool_quat: np.ndarray,
                     depth: float | None = None) -> np.ndarray:
        """Joint-target offsets [N, 16] moving each activation fingertip onto the activation point (when
        ``p_act_obj`` is given) and ``press_depth`` beyond it along d_act (``press_iterations`` damped
        least-squares steps on the finger's kinematics, 1 = one linear step)."""
        sim = self.sim
        m = sim.model
        lay = sim.layout
        state = sim.get_state()
        out = np.zeros((sim.num_envs, len(self.hand)))
        jp = np.zeros((3, m.nv))
        d_world = quat_rotate(tool_quat, np.broadcast_to(ep.d_act_obj, (sim.num_envs, 3)))  # [N, 3]
        depth = self.cfg.press_depth if depth is None else depth  # < 0: stop outside the activation point
        goal = depth * d_world  # [N, 3] fingertip displacement
        pad = self.cfg.press_point == "pad"
        p_act = tips = None
        if ep.p_act_obj is not None:
            p_act = tool_pos + quat_rotate(tool_quat, np.broadcast_to(ep.p_act_obj, (sim.num_envs, 3)))
            if pad:  # the pad centre one radius outside the point: its contact point on the point
                radius = m.geom_size[self.pad_geoms, 0][ep.finger.astype(int)]  # [N]
                p_act = p_act - radius[:, None] * d_world
            else:
                tips = sim.fingertip_pos[np.arange(sim.num_envs), ep.finger.astype(int)]  # [N, 3]
        sig = mujoco.mjtState.mjSTATE_INTEGRATION
        for i in range(sim.num_envs):
            f = int(ep.finger[i])
            cols = self.finger_cols[f]
            sd = self._scratch
            mujoco.mj_setState(m, sd, state[i], sig)
            qadr = lay.qpos_adr[self.hand[cols]]
            q0 = sd.qpos[qadr].copy()
            site = int(lay.fingertip_site_ids[f])
            dq = np.zeros(len(cols))
            target = None
            for _ in range(max(1, self.cfg.press_iterations)):
                sd.qpos[qadr] = q0 + dq
                mujoco.mj_kinematics(m, sd)
                mujoco.mj_comPos(m, sd)
                point = sd.geom_xpos[self.pad_geoms[f]] if pad else sd.site_xpos[site]
                if target is None:  # the first pass is the current pose: reach from the pad (or the tip)
                    g = goal[i]
                    if p_act is not None:
                        reach = p_act[i] - (point if pad else tips[i])
                        g = g + reach * min(1.0, 0.05 / max(float(np.linalg.norm(reach)), 1e-9))  # <= 5 cm
                    target = point + g
                if pad:
                    mujoco.mj_jac(m, sd, jp, None, point, int(m.geom_bodyid[self.pad_geoms[f]]))
                else:
                    mujoco.mj_jacSite(m, sd, jp, None, site)
                jac = jp[:, lay.dof_adr[self.hand[cols]]]  # [3, 4]
                err = target - point
                dq = np.clip(dq + jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(3), err), -0.8, 0.8)
            out[i, cols] = dq
        return out

    def place_tool(self, pos: np.ndarray, quat: np.ndarray) -> None:
        """Put the tool of every world at (pos [N, 3], quat [N, 4]) at rest (after ``sim.reset``)."""
        sim = self.sim
        adr = self.built.object(self.tool).free_qpos_adr
        state = sim.get_state()
        state[:, self._q_off + adr : self._q_off + adr + 3] = pos
        state[:, self._q_off + adr + 3 : self._q_off + adr + 7] = quat
        targets = sim.robot_qpos_target.copy()
        sim.set_state(state)
        sim.set_joint_targets(targets)

    def _track(self, pos, quat, hand) -> None:
        sim = self.sim
        ids = np.arange(sim.num_envs)
        t = sim.robot_qpos_target.copy()
        q = sim.robot_qpos[:, self.arm]
        step = self.ctrl.arm_step(ids, pos, quat, t[:, self.arm])
        # anti-windup: a palm blocked by contact must not run its targets away from the measured joints
        t[:, self.arm] = np.clip(step, q - self.cfg.max_lead, q + self.cfg.max_lead)
        t[:, self.hand] = hand
        sim.set_joint_targets(t)
        sim.step()

    def _tool_pose(self):
        return self.sim.object_pos(self.tool), self.sim.object_quat(self.tool)

    # ------------------------------------------------------------------------------------------ run

    def run(self, ep: Episode, action: np.ndarray | None = None, *, render=None) -> Outcome:
        """Execute in every world (after ``sim.reset``); ``render(sim) -> frame`` records world 0."""
        sim, c = self.sim, self.cfg
        n = sim.num_envs
        a = np.zeros((n, ACTION_DIM)) if action is None else np.clip(np.asarray(action, float), -1, 1)
        rng = sim.layout.joint_range[self.hand]  # [16, 2]
        grasp_j = np.clip(ep.joints + c.grasp_residual * a[:, IX_GRASP], rng[:, 0], rng[:, 1])
        frac = np.clip(c.pregrasp_fraction + 0.4 * a[:, IX_PRE], 0.0, 1.0)
        pre_j = np.clip(ep.joints * frac, rng[:, 0], rng[:, 1])
        squeeze_j, actuate_j = grasp_j.copy(), grasp_j.copy()
        for f, k in FINGER_GROUP.items():
            rows = ep.finger == k
            for g, idx in self.flex.items():
                if g == f:
                    actuate_j[np.ix_(rows, idx)] += c.actuate_close
                else:
                    squeeze_j[np.ix_(rows, idx)] += c.squeeze
                    actuate_j[np.ix_(rows, idx)] += c.squeeze
        squeeze_j = np.clip(squeeze_j, rng[:, 0], rng[:, 1])
        actuate_j = np.clip(actuate_j, rng[:, 0], rng[:, 1])
        tp0, tq0 = self._tool_pose()
        gp, gq = self.world_palm(ep, a, tp0, tq0)
        normal = quat_rotate(gq, np.broadcast_to([0.0, 0.0, 1.0], gp.shape))  # palm +z: towards the tool
        frames: list[np.ndarray] = []

        def rec():
            if render is not None and sim.episode_step[0] % 3 == 0:
                frames.append(render(sim))

        self._teleport(gp - c.prepre_backoff * normal, gq, pre_j)
        rec()
        for s in range(c.approach_steps):
            u = (s + 1) / c.approach_steps
            back = c.prepre_backoff + (c.pregrasp_backoff - c.prepre_backoff) * u
            self._track(gp - back * normal, gq, pre_j)
            rec()
        for s in range(c.grasp_steps):
            u = (s + 1) / c.grasp_steps
            self._track(gp - c.pregrasp_backoff * (1 - u) * normal, gq, pre_j)
            rec()
        for s in range(c.close_steps):
            u = min(1.0, (s + 1) / (0.7 * c.close_steps))
            self._track(gp, gq, pre_j + (squeeze_j - pre_j) * u)
            rec()
        tp1, tq1 = self._tool_pose()
        pp1, pq1 = sim.palm_pos.copy(), sim.palm_quat.copy()
        rel0 = quat_rotate(quat_conj(pq1), tp1 - pp1)  # [N, 3] tool in the palm frame after closing
        for s in range(c.lift_steps):
            u = min(1.0, (s + 1) / (0.8 * c.lift_steps))
            self._track(pp1 + np.array([0, 0, c.lift_height * u]), pq1, squeeze_j)
            rec()
        tp2, tq2 = self._tool_pose()
        pp2, pq2 = sim.palm_pos.copy(), sim.palm_quat.copy()
        drift_lift = np.linalg.norm(quat_rotate(quat_conj(pq2), tp2 - pp2) - rel0, axis=-1)
        lifted = (tp2[:, 2] - tp1[:, 2]) >= c.lift_min * 0.9
        stable = lifted & (drift_lift <= c.stable_dist)
        # palm goal keeping the tool-in-palm pose measured now
        q_tp = quat_mul(quat_conj(tq2), pq2)  # palm in tool frame
        p_tp = quat_rotate(quat_conj(tq2), pp2 - tp2)
        goal_pq = quat_mul(ep.goal_quat, q_tp)
        goal_pp = ep.goal_pos + quat_rotate(ep.goal_quat, p_tp)
        # joint-space move to the IK solution of the palm goal (large tool rotations made resolved-rate
        # tracking diverge near the arm's limits), then palm-space correction at the goal
        q_start = sim.robot_qpos[:, self.arm].copy()  # [N, A]
        ramp = int(0.75 * c.move_steps)
        if c.move_waypoints > 0:
            wps = self._ik_path(pp2, pq2, goal_pp, goal_pq, c.move_waypoints)  # [K + 1, N, A], wps[0] = now
            u = np.linspace(0.0, c.move_waypoints, ramp + 1)[1:]
            lo = np.minimum(np.floor(u).astype(int), c.move_waypoints - 1)
            path = [wps[i] + (wps[i + 1] - wps[i]) * (x - i) for i, x in zip(lo, u, strict=True)]
        else:
            q_goal = self._ik(goal_pp, goal_pq)
            path = [q_start + (q_goal - q_start) * (s + 1) / ramp for s in range(ramp)]
        for s in range(c.move_steps):
            if s < ramp:
                t = sim.robot_qpos_target.copy()
                t[:, self.arm] = path[s]
                t[:, self.hand] = squeeze_j
                sim.set_joint_targets(t)
                sim.step()
            else:
                self._track(goal_pp, goal_pq, squeeze_j)
            rec()
        tp3, tq3 = self._tool_pose()
        eff = tp3 + quat_rotate(tq3, np.broadcast_to(ep.p_eff_obj, tp3.shape))
        goal_eff = ep.goal_pos + quat_rotate(ep.goal_quat, np.broadcast_to(ep.p_eff_obj, tp3.shape))
        eff_dist = np.linalg.norm(eff - goal_eff, axis=-1)
        ax = quat_rotate(tq3, np.broadcast_to(ep.axis_obj, tp3.shape))
        gax = quat_rotate(ep.goal_quat, np.broadcast_to(ep.axis_obj, tp3.shape))
        axis_cos = (ax * gax).sum(-1)
        up = np.broadcast_to([0.0, 0.0, 1.0], tp3.shape)
        upright_cos = (quat_rotate(tq3, up) * quat_rotate(ep.goal_quat, up)).sum(-1)
        moved = stable & (eff_dist <= c.moved_dist) & (axis_cos >= np.cos(np.radians(c.moved_angle_deg)))
        act_level = np.zeros(n)
        force = np.zeros(n)
        collision = sim.penetration("target") > 0.002
        adr, thr, rest = sim.layout.objects[self.tool].activation
        if ep.d_act_obj is not None:
            actuate_j = squeeze_j + self._press_delta(ep, tp3, tq3)
        staged = ep.d_act_obj is not None and c.press_standoff > 0
        reach_j = squeeze_j + self._press_delta(ep, tp3, tq3, -c.press_standoff) if staged else squeeze_j
        if c.actuate_squeeze:
            for f, k in FINGER_GROUP.items():
                rows = ep.finger == k
                for g, idx in self.flex.items():
                    if g != f:
                        actuate_j[np.ix_(rows, idx)] += c.actuate_squeeze
            actuate_j = np.clip(actuate_j, rng[:, 0], rng[:, 1])
        half = c.actuate_steps // 2
        for s in range(c.actuate_steps):
            if staged and s < half:  # reach only
                u = min(1.0, (s + 1) / (0.5 * half))
                self._track(goal_pp, goal_pq, squeeze_j + (reach_j - squeeze_j) * u)
            elif staged:
                u = min(1.0, (s + 1 - half) / (0.5 * (c.actuate_steps - half)))
                self._track(goal_pp, goal_pq, reach_j + (actuate_j - reach_j) * u)
            else:
                u = min(1.0, (s + 1) / (0.5 * c.actuate_steps))
                self._track(goal_pp, goal_pq, squeeze_j + (actuate_j - squeeze_j) * u)
            q = sim.get_state()[:, self._q_off + adr]
            act_level = np.maximum(act_level, np.abs(q - rest) / thr)
            force = np.maximum(force, sim.contact_forces(self.tool)[np.arange(n), ep.finger])
            collision |= sim.penetration("target") > 0.002
            rec()
        tp4, _ = self._tool_pose()
        pp4, pq4 = sim.palm_pos.copy(), sim.palm_quat.copy()
        drift = np.linalg.norm(quat_rotate(quat_conj(pq4), tp4 - pp4) - rel0, axis=-1)
        actuated = stable & (act_level >= 1.0) & (drift <= 2 * c.stable_dist)
        return Outcome(stable, lifted, moved, actuated, stable & moved & actuated, drift, eff_dist, axis_cos,
                       upright_cos, act_level, force, collision, frames)


__all__ = ["ACTION_DIM", "FINGER_GROUP", "OBS_DIM", "Episode", "GMAConfig", "GraspMoveActuate", "Outcome"]
