"""Scripted demonstrator for Adroit Relocate (privileged simulator state; D4RL's teleoperated data cannot be
downloaded here).

The arm servo turns palm-site targets into arm joint targets by damped least squares on a kinematic copy of
the model, rate-limited per step, and sends them with gravity compensation (the arm's affine position
servos, ``force = kp*ctrl - kb*q``, sag by several cm under the hand's weight otherwise). Relocate: hover
10 cm above the ball → descend onto it → close the fingers (MCP-heavy wrap) → lift → carry the ball to the
target keeping the grasp offset.

A scripted hammer controller on the same servo was measured and removed (0 of 20 episodes: the palm cannot
get low enough for a power grasp and the fingertip pinch lets the hammer slip; see docs/diffusion.md); the
hammer demonstrator is the sampling-MPC one in :mod:`dexforge.diffusion.mpc_hammer`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dexforge.errors import DexforgeError


class _ArmServo:
    """Palm-position servo over the first ``n_arm`` joints (rate-limited IK + gravity compensation)."""

    def __init__(self, env, n_arm: int, ik_joints: list[int], weights: np.ndarray, rate: float):
        import mujoco

        self._mj = mujoco
        self.u = env.unwrapped
        self.m = self.u.model
        self.kd = mujoco.MjData(self.m)
        self.n_arm, self.ik_joints, self.rate = n_arm, ik_joints, rate
        self.w = np.asarray(weights, dtype=np.float64)  # [len(ik_joints)] inverse cost per joint
        self.ratio = -self.m.actuator_biasprm[:, 1] / self.m.actuator_gainprm[:, 0]  # [nu]
        self.site = self.u.S_grasp_site_id
        self.q = self.u.data.qpos[: self.m.nu].copy()  # [nu] joint targets

    def reset(self) -> None:
        self.q = self.u.data.qpos[: self.m.nu].copy()

    def ik(self, target: np.ndarray, iters: int = 15) -> np.ndarray:
        m, kd, mj, J_ = self.m, self.kd, self._mj, self.ik_joints
        kd.qpos[:] = self.u.data.qpos
        kd.qpos[: self.n_arm] = self.q[: self.n_arm]
        jac = np.zeros((3, m.nv))
        W = np.diag(self.w)
        lo, hi = m.jnt_range[J_, 0], m.jnt_range[J_, 1]
        for _ in range(iters):
            mj.mj_kinematics(m, kd)
            mj.mj_comPos(m, kd)
            mj.mj_jacSite(m, kd, jac, None, self.site)
            Jw = jac[:, J_] @ W  # [3, k]
            err = target - kd.site_xpos[self.site]
            dq = W @ Jw.T @ np.linalg.solve(Jw @ Jw.T + 1e-4 * np.eye(3), err)
            kd.qpos[J_] = np.clip(kd.qpos[J_] + dq, lo, hi)
        return kd.qpos[: self.n_arm].copy()

    def move_palm(self, target: np.ndarray) -> None:
        qd = self.ik(target)
        self.q[: self.n_arm] += np.clip(qd - self.q[: self.n_arm], -self.rate, self.rate)

    def action(self, n_comp: int) -> np.ndarray:
        """Normalized action for the joint targets ``q``, gravity-compensated on the first ``n_comp`` joints."""
        d = self.u.data
        ctrl = self.q * self.ratio  # [nu]
        ctrl[:n_comp] += d.qfrc_bias[:n_comp] / self.m.actuator_gainprm[:n_comp, 0]
        return np.clip((ctrl - self.u.act_mean) / self.u.act_rng, -1.0, 1.0).astype(np.float32)


@dataclass
class RelocateScriptConfig:
    """Knobs of the scripted relocate controller."""

    hover: float = 0.1
    """Height (m) above the ball of the pre-grasp pose."""
    descend_steps: int = 20
    """Steps of the vertical descent onto the ball."""
    grasp_steps: int = 16
    """Steps spent closing the fingers."""
    lift: float = 0.1
    """Lift height (m) before carrying."""
    lift_steps: int = 20
    """Steps spent lifting."""
    rate: float = 0.03
    """Max change of an arm joint target per step (m or rad)."""
    flex: tuple[float, float, float] = (1.4, 0.8, 0.3)
    """Finger flexion targets (MCP, PIP, DIP) of the four fingers when closed (rad)."""
    thumb: tuple[float, float, float, float, float] = (0.2, 1.2, 0.1, 0.3, -0.6)
    """Thumb joint targets THJ4..THJ0 when closed (rad)."""
    noise: float = 0.0
    """Std of Gaussian noise added to the normalized actions (demo diversity)."""


_RELOC_FLEX = [9, 10, 11, 13, 14, 15, 17, 18, 19, 22, 23, 24]  # FF/MF/RF/LF J2, J1, J0 (qpos = actuator index)


class RelocateScript:
    """Stateful scripted policy for ``AdroitHandRelocate-v1``."""

    def __init__(self, env, cfg: RelocateScriptConfig, rng: np.random.Generator):
        self.u, self.cfg, self.rng = env.unwrapped, cfg, rng
        # IK over the three slides (cheap) and two arm rotations (costly: they tilt the hand)
        self.servo = _ArmServo(env, 6, [0, 1, 2, 3, 4], np.array([1.0, 1.0, 1.0, 0.3, 0.3]), cfg.rate)
        self.phase, self.tp = 0, 0
        self.b0 = self.hold = self.rel = None

    def act(self) -> np.ndarray:
        d, c, u = self.u.data, self.cfg, self.u
        ball = d.xpos[u.obj_body_id].copy()
        palm = d.site_xpos[u.S_grasp_site_id].copy()
        tgt = d.site_xpos[u.target_obj_site_id].copy()
        self.tp += 1
        grip = 1.0
        if self.phase == 0:  # hover above the ball
            target, grip = ball + np.array([0.0, 0.0, c.hover]), 0.0
            if np.linalg.norm(target - palm) < 0.02 or self.tp > 70:
                self.phase, self.tp, self.b0 = 1, 0, ball.copy()
        elif self.phase == 1:  # straight down
            frac = max(0.0, 1.0 - self.tp / c.descend_steps)
            target, grip = self.b0 + np.array([0.0, 0.0, c.hover * frac]), 0.0
            if (self.tp >= c.descend_steps and np.linalg.norm(target - palm) < 0.015) or self.tp > c.descend_steps + 15:
                self.phase, self.tp, self.hold = 2, 0, target.copy()
        elif self.phase == 2:  # close the fingers
            target, grip = self.hold, min(1.0, self.tp / (0.75 * c.grasp_steps))
            if self.tp > c.grasp_steps:
                self.phase, self.tp, self.rel = 3, 0, palm - ball
        elif self.phase == 3:  # lift
            target = self.hold + np.array([0.0, 0.0, c.lift])
            if self.tp > c.lift_steps:
                self.phase, self.tp = 4, 0
        else:  # carry the ball to the target
            target = tgt + self.rel
        s = self.servo
        s.move_palm(target)
        s.q[_RELOC_FLEX] = np.tile(np.asarray(c.flex), 4) * grip
        s.q[25:30] = np.asarray(c.thumb) * grip
        a = s.action(n_comp=8)
        if c.noise > 0:
            a = np.clip(a + self.rng.normal(0.0, c.noise, size=a.shape), -1.0, 1.0).astype(np.float32)
        return a


def _collect(env: str, make_policy, n_episodes: int, seed: int, goal_set: str, keep_failures: bool,
             episode_steps: int, success_fn, hint: str = "rerun with more --episodes or --keep-failures"):
    from dexforge.diffusion.data import _pad
    from dexforge.diffusion.envs import make_env, obs_to_state, set_goal

    e = make_env(env, max_episode_steps=episode_steps)
    rng = np.random.default_rng(seed)
    S, A, L, ok, flags = [], [], [], [], []
    for ep in range(n_episodes):
        e.reset(seed=seed * 100_000 + ep)
        set_goal(env, e, goal_set, rng)
        obs = e.unwrapped._get_obs()
        pol = make_policy(e, rng)
        states, actions, info = [obs_to_state(env, obs)], [], {}
        for _ in range(episode_steps):
            a = pol.act()
            obs, _, term, trunc, info = e.step(a)
            actions.append(a)
            states.append(obs_to_state(env, obs))
            if term or trunc:
                break
        success = bool(success_fn(e, info))
        flags.append(success)
        if success or keep_failures:
            S.append(np.stack(states))
            A.append(np.stack(actions))
            L.append(len(actions))
            ok.append(success)
    e.close()
    if not S:
        raise DexforgeError(f"the scripted {env} controller produced no successful demonstration in {n_episodes} "
                            f"episodes; {hint}")
    stats = {"attempts": n_episodes, "kept": len(S), "success_rate": float(np.mean(flags)), "goal_set": goal_set,
             "source": "scripted"}
    return _pad(S, A, L, ok, env=env, source="scripted"), stats


def collect_relocate_demos(n_episodes: int = 100, *, seed: int = 0, goal_set: str = "full",
                           keep_failures: bool = False, noise: float = 0.0,
                           episode_steps: int = 200):
    """Scripted relocate demonstrations; targets from :func:`envs.set_goal` (``train-half``: right half of the
    table). Success = the env's own flag at the last step (ball within 10 cm of the target)."""
    def make(e, rng):
        cfg = RelocateScriptConfig(noise=noise, rate=float(rng.uniform(0.025, 0.035)),
                                   lift=float(rng.uniform(0.08, 0.12)))
        return RelocateScript(e, cfg, rng)

    return _collect("relocate", make, n_episodes, seed, goal_set, keep_failures, episode_steps,
                    lambda e, info: info.get("success", False))
