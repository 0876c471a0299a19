"""Configs, results and the error of the motion-planning stages (:mod:`dexforge.control.motion_planning`
re-exports every name here)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from dexforge.errors import DexforgeError

FailureReason = Literal["ik_failed", "start_in_collision", "goal_in_collision", "no_plan", "invalid_path", "bad_target"]


class PlanningError(DexforgeError):
    """IK or motion planning failed. ``reason`` is a :data:`FailureReason`; ``target`` describes the goal."""

    def __init__(self, message: str, *, reason: FailureReason, target: str = ""):
        self.reason = reason
        self.target = target
        super().__init__(message)


# --------------------------------------------------------------------------------------------- configs


@dataclass
class IKConfig:
    """Settings of the palm-pose IK (mink differential IK iterated to convergence)."""

    pos_tol: float = 5e-3
    """Position error (m) below which the IK counts as solved."""
    rot_tol: float = 0.2
    """Orientation error (rad) below which the IK counts as solved."""
    position_cost: float = 1.0
    """Weight of the position residual (position has priority over orientation)."""
    orientation_cost: float = 0.2
    """Weight of the orientation residual."""
    max_iters: int = 150
    """Iterations per attempt."""
    restarts: int = 12
    """Extra attempts from random arm configurations when the first (from the current pose) fails."""
    lm_damping: float = 1e-2
    """Levenberg-Marquardt damping of the frame task (robustness far from the target)."""
    posture_cost: float = 1e-3
    """Weak pull towards the seed configuration (picks a solution near it)."""
    seed: int = 0
    """Seed of the random restarts."""
    require_collision_free: bool = True
    """Reject IK solutions that collide (the planner needs a valid goal); keep searching restarts."""


@dataclass
class PlannerConfig:
    """Settings of the OMPL joint-space planner and the trajectory it produces."""

    planner: Literal["RRTConnect", "RRT", "RRTstar", "BITstar", "PRM"] = "RRTConnect"
    """OMPL geometric planner class."""
    time_limit: float = 5.0
    """Planning time budget (s) before :class:`PlanningError` (``no_plan``)."""
    plan_attempts: int = 3
    """Plans tried when a simplified path fails the finer collision check of its trajectory."""
    check_step: float = 0.02
    """Joint-space resolution (rad, max-norm) at which motions are collision-checked."""
    range: float | None = None
    """RRT extension step (rad, Euclidean); None lets OMPL choose."""
    max_joint_speed: float = 1.0
    """Peak joint speed (rad/s) of the time-parameterised trajectory."""
    penetration_tol: float = 1e-3
    """Contacts shallower than this (m) do not count as collisions."""
    try_direct: bool = True
    """Skip the planner when the straight joint-space segment is already collision-free."""
    seed: int | None = 0
    """Seed of OMPL's random number generator, re-set before every plan (same start, goal and scene -> same
    path, whatever was planned before in the process); None keeps OMPL's process-wide stream."""
    unbounded_limit: float = 2 * np.pi
    """Bounds used for joints without limits."""


# --------------------------------------------------------------------------------------------- results


@dataclass
class IKResult:
    """Outcome of :func:`solve_ik`."""

    success: bool
    q: np.ndarray  # [A] arm joint values
    qpos: np.ndarray  # [nq] full configuration (non-arm entries as in the seed)
    pos_error: float
    """Palm position residual (m)."""
    rot_error: float
    """Palm orientation residual (rad)."""
    attempts: int
    iterations: int
    collision_free: bool


@dataclass
class MotionPlan:
    """A collision-free joint trajectory for the arm, sampled at the control rate."""

    joint_index: np.ndarray  # [A] indices into the robot joints (and actuators)
    qpos_adr: np.ndarray  # [A]
    waypoints: np.ndarray  # [K, A] simplified geometric path, start to goal
    positions: np.ndarray  # [T, A] position targets, one per control step (last = goal)
    dt: float
    """Control period (s) between rows of ``positions``."""
    target_pos: np.ndarray  # [3]
    target_quat: np.ndarray  # [4]
    ik: IKResult
    planning_time_s: float
    """Wall time of IK + planning + simplification + parameterisation."""
    planner: str
    """``direct`` when the straight segment was free, else the OMPL planner name."""
    collision_checks: int
    target_desc: str = ""

    @property
    def duration(self) -> float:
        return len(self.positions) * self.dt

    @property
    def goal(self) -> np.ndarray:
        return self.positions[-1]


@dataclass
class PlanRecord:
    """A recorded planning attempt (success or failure), JSON-friendly via :meth:`as_dict`."""

    success: bool
    target: str
    reason: str | None = None
    message: str = ""
    planning_time_s: float = 0.0
    steps: int = 0
    plan: MotionPlan | None = field(default=None, repr=False)

    def as_dict(self) -> dict[str, Any]:
        return {
            "success": self.success,
            "target": self.target,
            "reason": self.reason,
            "message": self.message,
            "planning_time_s": round(self.planning_time_s, 4),
            "steps": self.steps,
        }


@dataclass
class ExecutionResult:
    """Outcome of running a plan: final palm errors against the plan's target."""

    pos_error: float  # m
    rot_error: float  # rad
    joint_error: float
    """Max |q - goal| over the arm joints (rad) at the end."""
    control_steps: int
