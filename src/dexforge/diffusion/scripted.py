"""Scripted door demonstrator (replaces D4RL's teleoperated data, which cannot be downloaded).

Phases (``DoorScript.phase``):

* ``reach`` / ``grasp``: approach a point in front of the handle, close the fingers around the lever;
* ``unlatch``: press the lever down while rolling the forearm until the latch is released;
* ``pull``: pull the handle along the door's arc towards a hinge *reference* angle that moves to the goal
  at most ``pull_speed`` per step and closes a fraction ``pull_gain`` of the remaining error per step, so
  the door (≈ 1 kg m² about the hinge, mostly the latch) slows down before the goal instead of coasting
  past it;
* ``hold``: once within ``hold_tol`` of the goal the same feedback law keeps the grip at the goal until
  the episode ends (hinge friction and the grip hold the door);
* ``released`` (perturbation, ``release_at``): the grip is lost while pulling; the fingers open, the arm
  stops, and the door coasts 0.05-0.3 rad on and stays (hinge friction 2 N m).

Palm targets are turned into arm joint targets with damped least-squares IK on a kinematic copy of the
model. Adroit's arm actuators are affine (``force = kp*ctrl - kb*q``), so the joint equilibrium is
``q = kp/kb * ctrl``; commands are scaled by that ratio and, while pulling, led ahead of the measured
joint positions (``overdrive``) because the servos lag their targets by ≈ 10 steps (kb 200 vs damping 20).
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
    """Target hinge angle (rad) the controller opens the door to and holds."""
    latch_release: float = 1.38
    """Latch angle (rad) after which the controller starts pulling."""
    press_lead: float = 0.5
    """How far (rad) the lever-pressing target leads the measured latch angle."""
    arm_rate: float = 0.06
    """Max change of an arm joint target per step (rad or m) while touching the door."""
    overdrive: float = 0.5
    """Arm command lead ``k`` while pulling: the command is ``target + k * (target - q)`` (faster tracking)."""
    noise: float = 0.0
    """Std of Gaussian noise added to the normalized actions (demo diversity)."""
    reach_steps: int = 30
    """Steps spent approaching the handle."""
    grasp_steps: int = 12
    """Steps spent closing the fingers."""
    pull_speed: float = 0.05
    """Largest step (rad) of the pull's hinge reference per control step."""
    pull_gain: float = 0.1
    """Fraction of the remaining error the reference closes per step (slows the door down near the goal)."""
    pull_lead: float = 0.35
    """Largest distance (rad) of the reference from the measured hinge angle."""
    hold_tol: float = 0.03
    """Hinge error (rad) counted as being at the goal."""
    pause_prob: float = 0.0
    """Perturbation "hesitation": per pulling step, the probability that the operator pauses (the hinge
    reference stops where it is, the grip holds the door) for ``pause_steps`` steps."""
    pause_steps: tuple[int, int] = (5, 25)
    """Range of a pause's length (steps, drawn uniformly)."""
    release_at: float | None = None
    """Perturbation "grip loss": once pulling and the hinge passes this angle (rad), the hand opens and the
    arm stops where it is (targets = measured joints) for the rest of the episode; None: never."""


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
        self.hinge_jid = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, "door_hinge")
        self.door_bid = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_BODY, "door")
        self.reset()

    def reset(self) -> None:
        self.t = 0
        self.q = self.u.data.qpos[:28].copy()  # [28] joint targets
        self.roll = 0.0
        self.phase = "reach"
        self.phase_t = 0  # steps spent in the current phase
        self.ref: float | None = None  # hinge reference angle of the pull
        self.pause = 0  # steps left in the current hesitation pause

    # -- geometry ---------------------------------------------------------------------------------
    def _ik(self, target: np.ndarray, iters: int = 12) -> np.ndarray:
        """Arm joint targets (ARTz, ARRx, ARRy) putting the grasp site at ``target`` [3]."""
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

    def leaf_point(self, r: float, s: float, angle: float | None = None) -> np.ndarray:
        """World point at distance ``r`` from the hinge axis along the leaf and ``s`` off its mid-plane
        (s > 0: the handle's front side, s < 0: the back), for the door turned to ``angle`` (default: now)."""
        d = self.u.data
        hinge = d.xanchor[self.hinge_jid].copy()  # [3]
        R = d.xmat[self.door_bid].reshape(3, 3)
        ex, ey = R[:, 0].copy(), R[:, 1].copy()  # leaf: hinge -> free edge is -ex; front normal is -ey
        v = -r * ex - s * ey  # [3]
        if angle is not None:
            da = angle - float(d.qpos[28])
            c, sn = np.cos(da), np.sin(da)
            v = np.array([c * v[0] - sn * v[1], sn * v[0] + c * v[1], v[2]])
        return hinge + v

    def leaf_coords(self, p: np.ndarray) -> tuple[float, float]:
        """(r, s) of world point ``p`` in the leaf's frame (inverse of :meth:`leaf_point`, ignoring height)."""
        d = self.u.data
        R = d.xmat[self.door_bid].reshape(3, 3)
        v = p - d.xanchor[self.hinge_jid]
        return float(-v @ R[:, 0]), float(-v @ R[:, 1])

    def _set(self, phase: str) -> None:
        self.phase, self.phase_t = phase, 0

    # -- policy -----------------------------------------------------------------------------------
    def act(self) -> np.ndarray:
        """Normalized action in [-1, 1] for the current sim state."""
        d, c = self.u.data, self.cfg
        handle = d.site_xpos[self.hid].copy()
        hinge, latch = float(d.qpos[28]), float(d.qpos[29])
        err = c.goal - hinge
        off = np.array([0.0, -0.02, 0.0])
        rate = c.arm_rate
        if self.phase == "reach" and self.t >= c.reach_steps:
            self._set("grasp")
        if self.phase == "grasp" and self.phase_t >= c.grasp_steps:
            self._set("unlatch")
        if self.phase == "unlatch" and (latch >= c.latch_release or self.phase_t >= 40 and latch >= c.latch_release - 0.1):
            self._set("pull")
        if self.phase == "pull" and abs(err) <= c.hold_tol:
            self._set("hold")
        if self.phase == "pull" and hinge < 0.05 and self.phase_t >= 25:  # the latch caught: press again
            self._set("unlatch")
        if self.phase in ("pull", "hold") and c.release_at is not None and hinge >= c.release_at:
            self._set("released")
            self.q[:3] = d.qpos[:3]  # stop the arm where it is (its servos lag the targets by ~10 steps)

        grip, target = 0.0, None
        if self.phase == "released":  # fingers open, arm targets frozen: the door coasts and stops
            target = None
        elif self.phase == "reach":
            target = handle + np.array([0.0, -0.07, 0.0])
        elif self.phase == "grasp":
            target, grip = handle + off, min(1.0, self.phase_t / (0.7 * c.grasp_steps))
        elif self.phase == "unlatch":
            grip = 1.0
            target = self._handle_at(0.0, c.press_lead) + off + np.array([0.0, 0.0, -0.02])
            self.roll = min(self.roll + 0.12, 2.0)
        elif self.phase in ("pull", "hold"):  # hold: the same feedback law keeps the grip at the goal
            grip = 1.0
            if self.ref is None:
                self.ref = hinge
            if self.phase == "pull" and self.pause == 0 and c.pause_prob > 0 and self.rng.random() < c.pause_prob:
                self.pause = int(self.rng.integers(c.pause_steps[0], c.pause_steps[1] + 1))
                self.ref = hinge  # hold the door where it is
            if self.pause > 0:
                self.pause -= 1
            else:  # reference angle: approaches the goal at most pull_speed per step, exponentially near it
                self.ref = min(c.goal, self.ref + min(c.pull_speed, c.pull_gain * max(0.0, c.goal - self.ref)))
            self.ref = float(np.clip(self.ref, hinge - c.pull_lead, hinge + c.pull_lead))
            target = self._handle_at(self.ref - hinge, 0.0) + off
        if target is not None:
            qdes = self._ik(target)
            self.q[:3] += np.clip(qdes - self.q[:3], -rate, rate)
        self.q[3] = self.roll
        self.q[_FINGERS] = 1.4 * grip
        self.q[23:28] = _THUMB * grip
        cmd = self.q.copy()  # [28] commanded joint positions
        od = {"pull": c.overdrive, "hold": c.overdrive}
        lo, hi = self.m.actuator_ctrlrange[:3, 0] / self.ratio[:3], self.m.actuator_ctrlrange[:3, 1] / self.ratio[:3]
        cmd[:3] = np.clip(cmd[:3] + od.get(self.phase, 0.0) * (self.q[:3] - d.qpos[:3]), lo, hi)
        a = (cmd * self.ratio - self.u.act_mean) / self.u.act_rng
        if c.noise > 0:
            a = a + self.rng.normal(0.0, c.noise, size=a.shape)
        self.t += 1
        self.phase_t += 1
        return np.clip(a, -1.0, 1.0).astype(np.float32)
