"""Reusing motion plans across randomized worlds.

With domain randomization every world starts from a different state, so the exact-state plan cache of
:func:`dexforge.learn.eval.rollout_stage` never hits and each world pays a full OMPL plan (~1.2 s on this
CPU for the cabinet stand-off, 26k collision checks). A :class:`PlanLibrary` keeps the plans of one segment
and, for a new world whose start is close to a stored plan's start, re-solves only the IK (seeded at the
stored goal, so the same IK branch) and shifts the stored path onto the new start and goal (linear blend along
the path's arc length). The shifted path is time-parameterised and collision-checked in the new world at the
planner's resolution; only when the check fails (or nothing is close) does the world get a fresh plan, which
joins the library.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class PlanReuseConfig:
    """When a stored plan may be shifted onto a new world instead of planning from scratch."""

    enabled: bool = True
    """Off: every distinct start state is planned from scratch (the exact-state cache only)."""
    max_start_delta: float = 0.2
    """Largest arm-joint difference (rad, max-norm) between a stored plan's start and the new start."""
    max_goal_delta: float = 0.3
    """Largest arm-joint difference (rad, max-norm) between the stored goal and the new world's IK goal."""
    max_plans: int = 64
    """Stored plans per segment (the oldest is dropped beyond this)."""


@dataclass
class PlanLibrary:
    """The plans of one motion-planning segment, reused by shifting (see the module docstring)."""

    config: PlanReuseConfig = field(default_factory=PlanReuseConfig)
    plans: list[Any] = field(default_factory=list)
    """Stored :class:`~dexforge.control.motion_planning.MotionPlan` objects (fresh plans only)."""
    planned: int = 0
    """Worlds that got a fresh OMPL/direct plan."""
    reused: int = 0
    """Worlds that got a shifted stored plan."""
    rejected: int = 0
    """Shift attempts rejected (IK off-branch or the shifted path collides), then planned fresh."""
    seconds_planning: float = 0.0
    """Wall time in fresh plans."""
    seconds_reusing: float = 0.0
    """Wall time in shift attempts (IK + parameterisation + collision check), accepted or not."""

    def stats(self) -> dict[str, float]:
        return {"planned": self.planned, "reused": self.reused, "rejected": self.rejected,
                "seconds_planning": round(self.seconds_planning, 2), "seconds_reusing": round(self.seconds_reusing, 2)}

    def plan(self, built, data, pos: np.ndarray, quat: np.ndarray, *, ignore_objects=(), config=None,
             target_desc: str = ""):
        """A plan for the world ``data`` to the palm pose (``pos`` [3], ``quat`` [4]): shifted from a stored
        plan when possible, else :func:`~dexforge.control.motion_planning.plan_to_pose` (raises its
        :class:`~dexforge.control.motion_planning.PlanningError`)."""
        import time

        from dexforge.control.motion_planning import PlannerConfig, plan_to_pose

        pcfg = config or PlannerConfig()
        if self.config.enabled and self.plans:
            t0 = time.perf_counter()
            plan = self._shifted(built, data, pos, quat, ignore_objects, pcfg, target_desc)
            self.seconds_reusing += time.perf_counter() - t0
            if plan is not None:
                self.reused += 1
                return plan
            self.rejected += 1
        t0 = time.perf_counter()
        try:
            plan = plan_to_pose(built, data, pos, quat, ignore_objects=ignore_objects, config=pcfg,
                                target_desc=target_desc)
        finally:
            self.seconds_planning += time.perf_counter() - t0
        self.planned += 1
        self.plans.append(plan)
        if len(self.plans) > self.config.max_plans:
            self.plans.pop(0)
        return plan

    def _shifted(self, built, data, pos, quat, ignore_objects, pcfg, desc: str):
        from dexforge.control.collision import CollisionChecker
        from dexforge.control.motion_planning import (
            IKConfig,
            MotionPlan,
            arm_index,
            joint_bounds,
            solve_ik,
            time_parameterize,
        )

        arm = arm_index(built)
        qadr = built.robot.qpos_adr[arm]
        lo, hi = joint_bounds(built, arm, pcfg.unbounded_limit).T  # [A] each
        start = np.clip(data.qpos[qadr], lo, hi)  # [A]
        d_start = [float(np.max(np.abs(p.waypoints[0] - start))) for p in self.plans]
        best = int(np.argmin(d_start))
        if d_start[best] > self.config.max_start_delta:
            return None
        ref = self.plans[best]
        checker = CollisionChecker(built, arm, data.qpos, ignore_objects=ignore_objects,
                                   penetration_tol=pcfg.penetration_tol)
        seed = data.qpos.copy()
        seed[qadr] = ref.waypoints[-1]
        ik = solve_ik(built, pos, quat, seed, config=IKConfig(restarts=0), checker=checker)
        if not ik.success:
            return None
        goal = np.clip(ik.q, lo, hi)
        if float(np.max(np.abs(goal - ref.waypoints[-1]))) > self.config.max_goal_delta:
            return None
        wp = shift_path(ref.waypoints, start, goal)  # [K, A]
        positions = time_parameterize(wp, ref.dt, pcfg.max_joint_speed)  # [T, A]
        if not checker.path_valid(np.concatenate([start[None], positions]), pcfg.check_step):
            return None
        return MotionPlan(joint_index=arm, qpos_adr=qadr, waypoints=wp, positions=positions, dt=ref.dt,
                          target_pos=np.asarray(pos, dtype=float),
                          target_quat=np.asarray(quat, dtype=float) / np.linalg.norm(quat), ik=ik,
                          planning_time_s=0.0, planner="reused", collision_checks=checker.n_checks,
                          target_desc=desc)


def shift_path(waypoints: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """``waypoints`` [K, A] moved to begin at ``start`` [A] and end at ``goal`` [A]: each waypoint is offset
    by the start and goal offsets blended by its fraction of the path's (max-norm) arc length."""
    w = np.asarray(waypoints, dtype=float)
    seg = np.max(np.abs(np.diff(w, axis=0)), axis=1) if len(w) > 1 else np.zeros(0)  # [K-1]
    cum = np.concatenate([[0.0], np.cumsum(seg)])  # [K]
    s = cum / cum[-1] if cum[-1] > 1e-12 else np.linspace(0.0, 1.0, len(w))  # [K] in [0, 1]
    out = w + (1.0 - s)[:, None] * (start - w[0]) + s[:, None] * (goal - w[-1])
    out[0], out[-1] = start, goal
    return out
