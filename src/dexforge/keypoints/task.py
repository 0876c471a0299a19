"""IKER's RL task on the batched simulator: move one object's keypoints onto their targets (a ``VecTask``).

* Action: Δp (±2 cm) and Δr (±0.1 rad, axis-angle) of the end effector per control step, in [-1, 1],
  integrated into a commanded EE pose (kept within ``command_lead`` of the EE) and turned into arm joint targets by :class:`~dexforge.control.ik.BatchedDeltaPoseIK` (all worlds at once).
  The gripper stays closed.
* Grasp mode: a heuristic grasp. At reset the object is put in the closed gripper at a randomized grasp
  offset (±``grasp_noise`` in x/y, ±``grasp_yaw`` in yaw about the gripper axis) and carried rigidly (its
  free joint follows the EE every step); the pick itself is scripted, not learned (IKER trains with a
  heuristic grasp too). :meth:`release` lets go and the object settles under physics before scoring.
* Push mode: the gripper starts at a randomized pre-push pose behind the object (opposite the target
  direction, ``standoff`` from its extremity, fingertips at 30 % of the object's height above its support
  (0.5-3 cm), the hand's wide
  axis across the push direction) and must push it through contact.
* Observation (keypoint mode): EE pose, object pose, the object's keypoints, their targets and the
  differences; (pose mode) EE pose, object pose, target pose, position difference.
* Domain randomization at every reset: friction, mass, centre of mass, object position and yaw, robot joints.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
import torch

from dexforge.keypoints import reward as R
from dexforge.keypoints.pose import keypoints_at_pose
from dexforge.keypoints.proposal import KeypointSet
from dexforge.utils.quat import quat_angle, quat_conj, quat_from_axis_angle, quat_mul, quat_rotate

OBS_KEYPOINTS = 6
"""Keypoint slots in the observation (an object has at most 6 extremity keypoints; fewer repeat the last), so
every stage of one scenario has the same observation size and a policy can be reused across them."""


@dataclass
class TaskConfig:
    """One IKER stage as an RL task."""

    num_envs: int = 32
    """Worlds N."""
    episode_steps: int = 60
    """Control steps per episode (20 Hz: 3 s)."""
    settle_steps: int = 12
    """Steps after release (grasp mode) before the final poses are scored."""
    mode: str = "keypoint"
    """``keypoint`` (IKER) or ``pose`` (the pose baseline: pose-distance reward, pose observation)."""
    grasp_noise: float = 0.015
    """Randomized grasp offset half-width in x/y (m)."""
    grasp_yaw: float = 0.2
    """Randomized grasp yaw half-width (rad)."""
    standoff: float = 0.04
    """Push mode: gap between the gripper's start and the object's extremity (m)."""
    start_noise: float = 0.02
    """Push mode: uniform noise half-width on the gripper start (m)."""
    command_lead: float = 0.06
    """Most the commanded EE position may run ahead of the EE (m): bounds how hard a blocked push presses."""
    randomize: bool = True
    """Domain randomization on (friction 0.7-1.3x, mass 0.8-1.2x, CoM ±5 mm, pose ±1 cm / ±0.05 rad)."""
    reward: R.RewardConfig = field(default_factory=R.RewardConfig)
    """Reward terms and weights."""


def _randomization(cfg: TaskConfig):
    from dexforge.scene.config import RandomizationConfig

    if not cfg.randomize:
        return RandomizationConfig()
    return RandomizationConfig(object_pos=0.01, object_yaw=0.05, friction={"low": 0.7, "high": 1.3},
                               mass={"low": 0.8, "high": 1.2}, com=0.005, robot_qpos=0.02)


def _built(scene, carried: str | None):
    """The built scene; with ``carried``, contacts between that object and the robot are excluded (the
    heuristic grasp holds it rigidly, so finger-object contacts would only fight the attachment)."""
    import dataclasses

    from dexforge.scene.builder import build_scene

    built = build_scene(scene)
    if carried is None:
        return built
    m = built.model
    robot = [m.body(int(b)).name for b in built.robot.body_ids]
    for ob in built.objects[carried].body_ids:
        for rb in robot:
            built.spec.add_exclude(bodyname1=rb, bodyname2=m.body(int(ob)).name)
    return dataclasses.replace(built, model=built.spec.compile())


def _tip_drop(built) -> float:
    """Height (m) of the EE site above the gripper's lowest collision point at the home pose (hand pointing
    down; franka_gripper: 5 cm), so that a push start puts the fingertips, not the site, at pushing height.
    Only robot geoms within 15 cm below the site count (the hand, not the arm)."""
    m = built.model
    d = built.make_data()
    mujoco.mj_forward(m, d)
    site_z = float(d.site_xpos[built.robot.ee_site_id][2])
    low = site_z
    for g in np.asarray(built.robot.geom_ids, dtype=int):
        if not (m.geom_contype[g] or m.geom_conaffinity[g]):
            continue
        rot = d.geom_xmat[g].reshape(3, 3)
        bottom = (d.geom_xpos[g] + rot @ m.geom_aabb[g][:3])[2] - (np.abs(rot) @ m.geom_aabb[g][3:])[2]
        if site_z - 0.15 < bottom < low:
            low = float(bottom)
    return site_z - low


class KeypointTask:
    """N worlds of one IKER stage; implements :class:`dexforge.learn.vec_task.VecTask`."""

    device = "cpu"

    def __init__(self, scene, kps: KeypointSet, obj: str, ids: list[str], targets: np.ndarray, grasp: bool,
                 cfg: TaskConfig | None = None, *, target_pose: np.ndarray | None = None, seed: int = 0,
                 auto_reset: bool = True, starts: list[dict[str, np.ndarray]] | None = None):
        """``targets`` [k, 3] (or [C, k, 3] for C configurations), ``target_pose`` [7] or [C, 7] (pose mode).

        ``starts``: C dicts of free-object start poses [7]; world w plays configuration ``w % C`` (one policy
        trained over several start/end configurations of the same objects). None: the scene's own poses.
        """
        from dexforge.control.ik import BatchedDeltaPoseIK
        from dexforge.sim.batch import BatchSim

        self.cfg = cfg = cfg or TaskConfig()
        scene = scene.model_copy(deep=True)
        scene.randomization = _randomization(cfg)
        built = _built(scene, obj if grasp else None)
        self.sim = sim = BatchSim.from_scene(built, cfg.num_envs, seed=seed)
        self.tip_drop = _tip_drop(built)  # EE site above the fingertips' bottom (m)
        self.num_envs, self.max_episode_length, self.num_actions = cfg.num_envs, cfg.episode_steps, 6
        self.obj, self.grasp, self.auto_reset = obj, bool(grasp), auto_reset
        self.local = kps.local[kps.index(ids)]  # [k, 3] mover keypoints, body frame
        tg = np.asarray(targets, dtype=float)
        tg = tg[None] if tg.ndim == 2 else tg  # [C, k, 3]
        self.num_configs = len(tg)
        self.config_of = np.arange(self.num_envs) % self.num_configs  # [N] configuration of each world
        self.target = tg[self.config_of]  # [N, k, 3]
        self.target_pose = None
        if target_pose is not None:
            tp = np.asarray(target_pose, float)
            self.target_pose = (tp[None] if tp.ndim == 1 else tp)[self.config_of]  # [N, 7]
        self.starts = starts
        if starts is not None and len(starts) != self.num_configs:
            raise ValueError(f"{len(starts)} start configurations for {self.num_configs} target sets")
        a, b = np.unravel_index(np.argmax(np.linalg.norm(self.local[:, None] - self.local[None], axis=-1)),
                                (len(self.local),) * 2)
        self.centre_local = (self.local[a] + self.local[b]) / 2  # [3]
        self.half = np.abs(self.local - self.centre_local).max(0)  # [3] body-frame half extents
        self.ik = BatchedDeltaPoseIK(sim.model, sim.layout)
        self.arm = sim.layout.groups["arm"]
        self.grip = sim.layout.groups.get("gripper", np.zeros(0, np.int64))
        m = sim.model
        self._qpos0 = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_TIME)
        self._qvel0 = self._qpos0 + m.nq
        o = sim.layout.objects[obj]
        if o.free_qpos_adr is None:
            raise ValueError(f"object '{obj}' is fixed and cannot be moved")
        self._oq, self._od = int(o.free_qpos_adr), int(o.free_dof_adr)
        self._rng = np.random.default_rng(seed)
        self._off_pos = np.zeros((self.num_envs, 3))  # [N, 3] object origin in the EE frame
        self._off_quat = np.tile([1.0, 0, 0, 0], (self.num_envs, 1))  # [N, 4]
        self.attached = np.zeros(self.num_envs, dtype=bool)
        self._streak = np.zeros(self.num_envs, dtype=np.int64)
        self._prev_centre = np.zeros((self.num_envs, 3))
        self._cmd = sim.ee_pose.copy()  # [N, 7] commanded EE pose
        self.num_obs = int(self._obs().shape[1])

    # ------------------------------------------------------------------------------------------ state
    def keypoints(self) -> np.ndarray:
        """The mover's keypoints in every world. [N, k, 3]"""
        pose = self.sim.object_pose(self.obj)  # [N, 7]
        q = np.repeat(pose[:, None, 3:], len(self.local), 1)
        return pose[:, None, :3] + quat_rotate(q, np.broadcast_to(self.local, (self.num_envs, *self.local.shape)))

    def centre(self) -> np.ndarray:
        pose = self.sim.object_pose(self.obj)
        return pose[:, :3] + quat_rotate(pose[:, 3:], np.broadcast_to(self.centre_local, (self.num_envs, 3)))

    def target_keypoints(self) -> np.ndarray:
        """Target keypoints [k, 3] (pose mode: the keypoints carried by the target pose)."""
        if self.target_pose is not None:
            return keypoints_at_pose(self.local, self.target_pose)
        return self.target

    def distance(self) -> np.ndarray:
        """Mean keypoint distance to the targets (m). [N]"""
        return R.alignment(self.keypoints(), self.target_keypoints())

    def _obs(self) -> np.ndarray:
        ee, pose = self.sim.ee_pose, self.sim.object_pose(self.obj)
        if self.target_pose is not None:
            tp = self.target_pose
            return np.concatenate([ee, pose, tp, tp[:, :3] - pose[:, :3]], 1).astype(np.float32)
        pad = np.minimum(np.arange(OBS_KEYPOINTS), len(self.local) - 1)  # repeat the last keypoint
        kp = self.keypoints()[:, pad].reshape(self.num_envs, -1)
        tg = self.target_keypoints()[:, pad].reshape(self.num_envs, -1)
        return np.concatenate([ee, pose, kp, tg, tg - kp], 1).astype(np.float32)

    def _write(self, ids: np.ndarray, qpos_rows: dict[int, np.ndarray] | None = None, obj_pose=None) -> None:
        st = self.sim.get_state()
        if qpos_rows:
            for adr, vals in qpos_rows.items():
                st[ids, self._qpos0 + adr] = vals
        if obj_pose is not None:
            st[ids, self._qpos0 + self._oq : self._qpos0 + self._oq + 7] = obj_pose
            st[ids, self._qvel0 + self._od : self._qvel0 + self._od + 6] = 0.0
        self.sim.set_state(st[ids], ids)

    def _carry(self, ids: np.ndarray) -> None:
        ee = self.sim.ee_pose[ids]
        pos = ee[:, :3] + quat_rotate(ee[:, 3:], self._off_pos[ids])
        self._write(ids, obj_pose=np.concatenate([pos, quat_mul(ee[:, 3:], self._off_quat[ids])], 1))

    def _reset_worlds(self, ids: np.ndarray) -> None:
        if len(ids) == 0:
            return
        sim, n = self.sim, len(ids)
        sim.reset(ids)
        if self.starts is not None:
            self._place_starts(ids)
        if self.grasp:
            ee = sim.ee_pose[ids]
            pose = sim.object_pose(self.obj)[ids]
            noise = np.zeros((n, 3))
            noise[:, :2] = self._rng.uniform(-self.cfg.grasp_noise, self.cfg.grasp_noise, (n, 2))
            grasp_pt = pose[:, :3] + quat_rotate(pose[:, 3:], np.broadcast_to(self.centre_local, (n, 3)))
            top = np.zeros((n, 3))
            top[:, 2] = 0.6 * self._vertical_half(pose)  # grip the upper part: centre below the fingertips
            new_pos = pose[:, :3] + (ee[:, :3] + noise - grasp_pt) - top
            yaw = np.stack([quat_from_axis_angle([0, 0, 1], float(a)) for a in
                            self._rng.uniform(-self.cfg.grasp_yaw, self.cfg.grasp_yaw, n)])
            new_q = quat_mul(yaw, pose[:, 3:])
            new_pos = ee[:, :3] + quat_rotate(yaw, new_pos - ee[:, :3])
            self._off_pos[ids] = quat_rotate(quat_conj(ee[:, 3:]), new_pos - ee[:, :3])
            self._off_quat[ids] = quat_mul(quat_conj(ee[:, 3:]), new_q)
            self.attached[ids] = True
            self._carry(ids)
        else:
            c = self.centre()[ids]
            u = (self.target_keypoints()[ids].mean(1) - c)[:, :2]
            u = u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-6)
            pose = sim.object_pose(self.obj)[ids]
            ext = np.abs(quat_rotate(np.repeat(pose[:, None, 3:], len(self.local), 1), self.local - self.centre_local))
            reach = np.abs(np.einsum("nkd,nd->nk", ext[..., :2], u)).max(1)  # [n] extent along u
            start = np.zeros((n, 3))
            start[:, :2] = c[:, :2] - u * (reach + self.cfg.standoff)[:, None]
            start[:, :2] += self._rng.uniform(-self.cfg.start_noise, self.cfg.start_noise, (n, 2))
            bottom = c[:, 2] - self._vertical_half(pose)  # the surface the object stands on
            # fingertips' bottom at 30 % of the object's height (0.5-3 cm above its support): low on the object,
            # clear of the support, so the fingers do not drag on it
            start[:, 2] = bottom + np.clip(0.6 * (c[:, 2] - bottom), 0.005, 0.03) + self.tip_drop
            ee = sim.ee_pose[ids]
            # yaw the gripper so its wide axis (the hand's y) is across the push direction u
            yaw = np.stack([quat_from_axis_angle([0, 0, 1], float(a)) for a in np.arctan2(u[:, 1], u[:, 0])])
            quat = quat_mul(yaw, ee[:, 3:])
            q = sim.get_state()[ids, self._qpos0 : self._qpos0 + sim.model.nq]
            for _ in range(8):
                q[:, self.ik.arm_qadr] = self.ik.solve(q, start, quat)
            t = sim.targets.copy()
            t[np.ix_(ids, self.arm)] = q[:, self.ik.arm_qadr]
            self._write(ids, {int(a): q[:, a] for a in self.ik.arm_qadr})
            tt = sim.targets.copy()
            tt[ids] = t[ids]
            if len(self.grip):
                tt[np.ix_(ids, self.grip)] = 0.0
            sim.set_joint_targets(tt)
            self.attached[ids] = False
        self._streak[ids] = 0
        self._prev_centre[ids] = self.centre()[ids]
        self._cmd[ids] = sim.ee_pose[ids]

    def _place_starts(self, ids: np.ndarray) -> None:
        """Free objects of worlds ``ids`` to their configuration's start poses, with the task's pose noise."""
        st = self.sim.get_state()
        rnd = self.cfg.randomize
        for name, o in self.sim.layout.objects.items():
            if o.free_qpos_adr is None:
                continue
            a = self._qpos0 + int(o.free_qpos_adr)
            for w in ids:
                p = np.asarray(self.starts[self.config_of[w]].get(name, st[w, a : a + 7]), dtype=float).copy()
                if rnd:
                    p[:2] += self._rng.uniform(-0.01, 0.01, 2)
                    p[3:] = quat_mul(quat_from_axis_angle([0, 0, 1], float(self._rng.uniform(-0.05, 0.05))), p[3:])
                st[w, a : a + 7] = p
                st[w, self._qvel0 + int(o.free_dof_adr) : self._qvel0 + int(o.free_dof_adr) + 6] = 0.0
        self.sim.set_state(st[ids], ids)

    def _vertical_half(self, pose: np.ndarray) -> np.ndarray:
        """Half height of the object along world z at ``pose`` [n, 7] (from its keypoints). [n]"""
        rel = quat_rotate(np.repeat(pose[:, None, 3:], len(self.local), 1), self.local - self.centre_local)
        return np.abs(rel[..., 2]).max(1)

    # ---------------------------------------------------------------------------------------- VecTask
    def reset(self) -> torch.Tensor:
        self._reset_worlds(np.arange(self.num_envs))
        return torch.from_numpy(self._obs())

    def step(self, actions):
        sim, c = self.sim, self.cfg
        a = np.clip(np.asarray(actions.detach().cpu().numpy() if torch.is_tensor(actions) else actions, float), -1, 1)
        st = sim.get_state()
        qpos = st[:, self._qpos0 : self._qpos0 + sim.model.nq]
        ee = sim.ee_pose
        # the commanded EE pose integrates the deltas (a mocap-style target), held within ``lead`` of the EE
        lead = c.command_lead
        self._cmd[:, :3] = np.clip(self._cmd[:, :3] + a[:, :3] * self.ik.pos_scale, ee[:, :3] - lead, ee[:, :3] + lead)
        rot = a[:, 3:6] * self.ik.rot_scale
        ang = np.linalg.norm(rot, axis=1)
        axis = rot / np.maximum(ang, 1e-12)[:, None]
        dq = np.concatenate([np.cos(ang / 2)[:, None], np.sin(ang / 2)[:, None] * axis], 1)
        self._cmd[:, 3:] = quat_mul(dq, self._cmd[:, 3:])
        sol = self.ik.solve(qpos, self._cmd[:, :3], self._cmd[:, 3:])
        t = sim.targets.copy()
        t[:, self.arm] = sol
        if len(self.grip):
            t[:, self.grip] = 0.0
        sim.set_joint_targets(t)
        sim.step()
        held = np.flatnonzero(self.attached)
        if len(held):
            self._carry(held)
        kp = self.keypoints()
        centre = self.centre()
        tk = self.target_keypoints()
        dist = R.alignment(kp, tk)
        self._streak = np.where(dist < c.reward.success_distance, self._streak + 1, 0)
        success = self._streak >= c.reward.success_steps
        terms = {
            "gripper_object_distance": R.gripper_object_distance(sim.ee_pose[:, :3], centre),
            "direction": R.direction(self._prev_centre, centre, tk.mean(1), sim.control_dt),
            "alignment": dist if self.target_pose is None else self._pose_distance(),
            "success_bonus": success.astype(float),
            "motion": R.motion(a),
            "drop": R.drop(centre, c.reward.drop_height),
            "force": R.force(sim.contact_forces(self.obj), c.reward.force_limit),
        }
        rew = R.combine(terms, c.reward.weights)
        self._prev_centre = centre
        timeout = sim.episode_step >= self.max_episode_length
        dones = success | timeout | (terms["drop"] > 0)
        extras = {"time_outs": torch.from_numpy(timeout & ~success), "success": torch.from_numpy(success.copy()),
                  "terms": {k: torch.from_numpy(np.asarray(v, np.float32)) for k, v in terms.items()}}
        if self.auto_reset:
            self._reset_worlds(np.flatnonzero(dones))
        return (torch.from_numpy(self._obs()), torch.from_numpy(rew.astype(np.float32)), torch.from_numpy(dones),
                extras)

    def _pose_distance(self) -> np.ndarray:
        pose = self.sim.object_pose(self.obj)
        tp = self.target_pose
        return np.linalg.norm(pose[:, :3] - tp[:, :3], axis=1) + 0.1 * quat_angle(pose[:, 3:], tp[:, 3:])

    # ---------------------------------------------------------------------------------------- scoring
    def release(self) -> None:
        """Let go (grasp mode): stop carrying, open the gripper, lift 1 cm/step, and let the object settle."""
        self.attached[:] = False
        up = np.zeros((self.num_envs, 6))
        up[:, 2] = 0.5
        for _ in range(self.cfg.settle_steps):
            st = self.sim.get_state()
            qpos = st[:, self._qpos0 : self._qpos0 + self.sim.model.nq]
            t = self.sim.targets.copy()
            t[:, self.arm] = self.ik.solve_delta(qpos, self.sim.ee_pose, up[:, :3] * self.ik.pos_scale, up[:, 3:])
            if len(self.grip):
                t[:, self.grip] = 0.04
            self.sim.set_joint_targets(t)
            self.sim.step()

    def rollout(self, policy, seed: int | None = None) -> dict:
        """One episode in every world with ``policy`` (obs [N, O] -> actions [N, A]); no auto-reset; a world
        stops once successful (zero actions and the commanded pose held at the EE, so a lead left in the
        command does not push the object on). Returns per-world final distances and object poses after release."""
        auto, self.auto_reset = self.auto_reset, False
        try:
            if seed is not None:
                self.sim.reset(seed=seed)
            obs = self.reset()
            finished = np.zeros(self.num_envs, dtype=bool)
            for _ in range(self.max_episode_length):
                act = np.asarray(policy(obs), dtype=float)
                act[finished] = 0.0
                self._cmd[finished] = self.sim.ee_pose[finished]  # a finished world stops where its EE is
                obs, _, dones, extras = self.step(torch.as_tensor(act, dtype=torch.float32))
                finished |= extras["success"].numpy()
            if self.grasp:
                self.release()
            else:
                for _ in range(3):
                    self.sim.step()
            d = self.distance()
            poses = {n: self.sim.object_pose(n).copy() for n in self.sim.object_names}
            return {"distance": d, "success": d < self.cfg.reward.success_distance, "poses": poses,
                    "reached": finished}
        finally:
            self.auto_reset = auto
