"""Motion-planning stages: IK to a target palm pose (mink), a sampling-based joint-space plan (OMPL 2.x),
time parameterisation at the control rate, and execution on a scene.

Typical use::

    plan = plan_stage(built, data, stage.target)          # raises PlanningError when impossible
    result = execute_plan_mujoco(built, data, plan)       # or execute_plan(sim, plan, env_ids=...)
    result.pos_error                                      # final palm position error (m)

:func:`try_plan_stage` returns a :class:`PlanRecord` instead of raising, for runs that record failures.
Only the arm joints are planned (``built.robot.group_index["arm"]``); hand joints and objects are held at
their current values. Collision rules are documented in :mod:`dexforge.control.collision`.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from typing import Any

import mujoco
import numpy as np

from dexforge.control.collision import CollisionChecker
from dexforge.control.ik import mink_arm_problem, mink_iterate
from dexforge.control.ompl_plan import ompl_plan, time_parameterize
from dexforge.control.plan_types import (
    ExecutionResult,
    FailureReason,
    IKConfig,
    IKResult,
    MotionPlan,
    PlannerConfig,
    PlanningError,
    PlanRecord,
)
from dexforge.control.targets import resolve_target_pose
from dexforge.errors import require
from dexforge.utils.quat import quat_angle

__all__ = [
    "ExecutionResult", "FailureReason", "IKConfig", "IKResult", "MotionPlan", "PlannerConfig", "PlanRecord",
    "PlanningError", "arm_index", "describe_target", "execute_plan", "execute_plan_mujoco", "joint_bounds",
    "palm_pose", "plan_stage", "plan_to_pose", "plan_worlds", "solve_ik", "time_parameterize", "try_plan_stage",
]


# ------------------------------------------------------------------------------------------------ helpers


def arm_index(built) -> np.ndarray:
    """Robot joint indices [A] of the arm group (a clear PlanningError when the robot has none)."""
    idx = built.robot.group_index.get("arm")
    if idx is None or len(idx) == 0:
        raise PlanningError(
            f"robot '{built.robot.info.id}' has no 'arm' joint group; motion planning needs an arm "
            "(use an RL stage or a robot with an arm such as ur10e_shadow / franka_leap)",
            reason="bad_target",
        )
    return np.asarray(idx, dtype=np.int64)


def joint_bounds(built, index: np.ndarray, unbounded: float) -> np.ndarray:
    """[A, 2] joint ranges of ``index``, unlimited sides replaced by -/+ ``unbounded``."""
    rng = built.robot.joint_range[index].copy()  # [A, 2]
    rng[~np.isfinite(rng[:, 0]), 0] = -unbounded
    rng[~np.isfinite(rng[:, 1]), 1] = unbounded
    return rng


def palm_pose(built, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """Current palm site pose (pos [3], quat [4] wxyz) from ``data``'s kinematics."""
    sid = built.robot.palm_site_id
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, data.site_xmat[sid])
    return data.site_xpos[sid].copy(), q


def _fmt(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.3f}" for x in np.asarray(v).reshape(-1)) + "]"


# -------------------------------------------------------------------------------------------------- IK


def solve_ik(
    built,
    target_pos: np.ndarray,
    target_quat: np.ndarray,
    seed_qpos: np.ndarray,
    *,
    config: IKConfig | None = None,
    checker: CollisionChecker | None = None,
) -> IKResult:
    """Arm joints putting the palm site at (``target_pos`` [3], ``target_quat`` [4]); hand/objects held.

    Uses mink's QP differential IK with the frame task on the palm site, joint limits
    (``ConfigurationLimit``) and every non-arm DoF frozen exactly (``DofFreezingTask`` as a constraint).
    Starts from ``seed_qpos`` [nq], then from random arm configurations. Returns the best attempt; check
    ``success``. With a ``checker`` and ``config.require_collision_free``, colliding solutions are skipped.
    """
    mink = require("mink", "planning")
    cfg = config or IKConfig()
    model = built.model
    arm = arm_index(built)
    qadr = built.robot.qpos_adr[arm]  # [A]
    bounds = joint_bounds(built, arm, 2 * np.pi)
    site = model.site(built.robot.palm_site_id).name
    task, limits, constraints = mink_arm_problem(
        mink, model, site, built.robot.dof_adr[arm], position_cost=cfg.position_cost,
        orientation_cost=cfg.orientation_cost, lm_damping=cfg.lm_damping)
    quat = np.asarray(target_quat, dtype=float) / np.linalg.norm(target_quat)
    task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(wxyz=quat), np.asarray(target_pos, dtype=float)))
    posture = mink.PostureTask(model, cost=cfg.posture_cost)
    rng = np.random.default_rng(cfg.seed)
    seed = np.array(seed_qpos, dtype=float)  # [nq]
    best: IKResult | None = None
    iters_total = 0
    for attempt in range(1 + cfg.restarts):
        q0 = seed.copy()
        if attempt > 0:
            q0[qadr] = rng.uniform(bounds[:, 0], bounds[:, 1])
        q0[qadr] = np.clip(q0[qadr], bounds[:, 0], bounds[:, 1])
        _clip_limited(model, q0)  # a held joint slightly past its limit would make the QP infeasible
        conf = mink.Configuration(model, q0)
        posture.set_target(q0)
        stop = _Converged(conf, built.robot.palm_site_id, target_pos, quat, cfg)
        mink_iterate(mink, conf, [task, posture], iterations=cfg.max_iters, dt=1.0, damping=1e-6, limits=limits,
                     constraints=constraints, stop=stop)
        iters_total += stop.checks
        pos_err, rot_err = _pose_error(conf.data, built.robot.palm_site_id, target_pos, quat)
        q = conf.q[qadr].copy()
        reached = pos_err <= cfg.pos_tol and rot_err <= cfg.rot_tol
        free = checker.is_valid(q) if (checker is not None and reached) else True
        res = IKResult(success=bool(reached and (free or not cfg.require_collision_free)), q=q,
                       qpos=conf.q.copy(), pos_error=float(pos_err), rot_error=float(rot_err), attempts=attempt + 1,
                       iterations=iters_total, collision_free=bool(free))
        if res.success:
            return res
        if best is None or (res.pos_error + 0.1 * res.rot_error) < (best.pos_error + 0.1 * best.rot_error):
            best = res
    assert best is not None
    best.attempts = 1 + cfg.restarts
    best.iterations = iters_total
    return best


class _Converged:
    """``stop()`` of :func:`solve_ik`'s mink loop: True once the palm residual is within half the tolerances or
    stalls (at a limit or out of reach); counts its checks."""

    def __init__(self, conf, site_id: int, target_pos, target_quat, cfg: IKConfig):
        self.conf, self.site_id, self.pos, self.quat, self.cfg = conf, site_id, target_pos, target_quat, cfg
        self.err, self.checks = np.inf, 0

    def __call__(self) -> bool:
        self.checks += 1
        pos_err, rot_err = _pose_error(self.conf.data, self.site_id, self.pos, self.quat)
        prev, self.err = self.err, pos_err + rot_err
        solved = pos_err <= self.cfg.pos_tol * 0.5 and rot_err <= self.cfg.rot_tol * 0.5
        return solved or abs(prev - self.err) < 1e-6


def _clip_limited(model: mujoco.MjModel, qpos: np.ndarray) -> None:
    """Clip every limited hinge/slide joint of ``qpos`` [nq] into its range, in place."""
    scalar = (model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE) | (model.jnt_type == mujoco.mjtJoint.mjJNT_SLIDE)
    for j in np.flatnonzero(scalar & model.jnt_limited.astype(bool)):
        a = model.jnt_qposadr[j]
        qpos[a] = np.clip(qpos[a], model.jnt_range[j, 0], model.jnt_range[j, 1])


def _pose_error(data: mujoco.MjData, site_id: int, target_pos, target_quat) -> tuple[float, float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, data.site_xmat[site_id])
    return float(np.linalg.norm(data.site_xpos[site_id] - target_pos)), float(quat_angle(q, target_quat))


def plan_to_pose(
    built,
    data: mujoco.MjData,
    target_pos: np.ndarray,
    target_quat: np.ndarray,
    *,
    ignore_objects: Iterable[str] = (),
    config: PlannerConfig | None = None,
    ik_config: IKConfig | None = None,
    target_desc: str | None = None,
) -> MotionPlan:
    """Plan the arm from ``data``'s current state to the palm pose (``target_pos`` [3], ``target_quat`` [4]).

    ``data`` is not modified. Raises :class:`PlanningError` (``reason`` ``ik_failed``,
    ``start_in_collision``, ``no_plan`` or ``invalid_path``); its message names the target.
    """
    cfg = config or PlannerConfig()
    t0 = time.perf_counter()
    arm = arm_index(built)
    target_pos = np.asarray(target_pos, dtype=float)
    target_quat = np.asarray(target_quat, dtype=float)
    desc = target_desc or f"palm pose pos={_fmt(target_pos)} quat={_fmt(target_quat)}"
    qadr = built.robot.qpos_adr[arm]
    bounds = joint_bounds(built, arm, cfg.unbounded_limit)
    start = np.clip(data.qpos[qadr], bounds[:, 0], bounds[:, 1])  # [A]
    checker = CollisionChecker(built, arm, data.qpos, ignore_objects=ignore_objects,
                               penetration_tol=cfg.penetration_tol)
    if not checker.is_valid(start):
        hits = "; ".join(f"{c.geom1} vs {c.geom2} ({c.dist * 1000:.1f} mm)" for c in checker.collisions(start)[:4])
        raise PlanningError(f"cannot plan to {desc}: the start configuration is in collision ({hits})",
                            reason="start_in_collision", target=desc)
    seed = data.qpos.copy()
    seed[qadr] = start
    ik = solve_ik(built, target_pos, target_quat, seed, config=ik_config, checker=checker)
    if not ik.success:
        if not ik.collision_free:
            hits = "; ".join(f"{c.geom1} vs {c.geom2}" for c in checker.collisions(ik.q)[:3])
            msg = (f"IK failed for {desc}: the pose is reachable but every solution found collides ({hits}); "
                   "raise the offset, change the approach, or pass ignore_objects for a final approach")
        else:
            msg = (f"IK failed for {desc}: best residual {ik.pos_error * 100:.1f} cm / "
                   f"{np.degrees(ik.rot_error):.0f} deg after {ik.attempts} attempts; the target may be out of "
                   f"reach of robot '{built.robot.info.id}' — move the target closer or change its approach")
        raise PlanningError(msg, reason="ik_failed", target=desc)
    goal = np.clip(ik.q, bounds[:, 0], bounds[:, 1])
    checks0 = checker.n_checks
    waypoints = None
    dt = built.frame_skip * float(built.model.opt.timestep)
    planner = cfg.planner
    if cfg.try_direct and checker.path_valid(np.stack([start, goal]), cfg.check_step):
        waypoints, planner = np.stack([start, goal]), "direct"
    else:
        waypoints = ompl_plan(start, goal, bounds, checker, cfg, dt)
        if waypoints is None:
            raise PlanningError(f"no collision-free path to {desc} found within {cfg.time_limit:.1f} s "
                                f"({cfg.planner}); raise PlannerConfig.time_limit or clear the way",
                                reason="no_plan", target=desc)
    positions = time_parameterize(waypoints, dt, cfg.max_joint_speed)  # [T, A]
    if not checker.path_valid(np.concatenate([start[None], positions]), cfg.check_step):
        raise PlanningError(f"the parameterised path to {desc} collides; lower PlannerConfig.check_step",
                            reason="invalid_path", target=desc)
    return MotionPlan(
        joint_index=arm, qpos_adr=qadr, waypoints=waypoints, positions=positions, dt=dt,
        target_pos=target_pos, target_quat=target_quat / np.linalg.norm(target_quat), ik=ik,
        planning_time_s=time.perf_counter() - t0, planner=planner, collision_checks=checker.n_checks - checks0,
        target_desc=desc,
    )


def describe_target(target: Mapping[str, Any]) -> str:
    """Compact human description of a stage target dict, used in errors and records."""
    return "target {" + ", ".join(f"{k}: {v}" for k, v in target.items()) + "}"


def plan_stage(
    built,
    data: mujoco.MjData,
    target: Mapping[str, Any],
    *,
    config: PlannerConfig | None = None,
    ik_config: IKConfig | None = None,
    ignore_objects: Iterable[str] | None = None,
) -> MotionPlan:
    """Resolve a stage ``target`` dict (see :mod:`dexforge.control.targets`) and plan to it.

    ``ignore_objects`` defaults to the target's ``ignore_objects`` key, else nothing (pass
    ``[target["object"]]`` for a final approach that may touch the object).
    """
    pos, quat = resolve_target_pose(built, data, target)
    ignore = list(ignore_objects) if ignore_objects is not None else list(target.get("ignore_objects", ()))
    return plan_to_pose(built, data, pos, quat, ignore_objects=ignore, config=config, ik_config=ik_config,
                        target_desc=describe_target(target))


def try_plan_stage(built, data: mujoco.MjData, target: Mapping[str, Any], **kwargs) -> PlanRecord:
    """Like :func:`plan_stage`, but failures become a :class:`PlanRecord` with ``success=False``."""
    from dexforge.errors import ConfigError

    t0 = time.perf_counter()
    desc = describe_target(target) if isinstance(target, Mapping) else repr(target)
    try:
        plan = plan_stage(built, data, target, **kwargs)
    except PlanningError as exc:
        return PlanRecord(False, desc, exc.reason, str(exc), time.perf_counter() - t0)
    except ConfigError as exc:
        return PlanRecord(False, desc, "bad_target", str(exc), time.perf_counter() - t0)
    return PlanRecord(True, desc, None, "", plan.planning_time_s, len(plan.positions), plan)


# --------------------------------------------------------------------------------------------- execution


def execute_plan_mujoco(built, data: mujoco.MjData, plan: MotionPlan, *, settle_steps: int = 20) -> ExecutionResult:
    """Run ``plan`` on a plain ``MjData`` as position targets (frame skip = ``built.frame_skip``).

    Arm actuators get each row of ``plan.positions`` for one control step, then the goal is held for
    ``settle_steps`` more; other actuators keep their current ``ctrl`` (hand held). ``data`` is advanced.
    """
    act = built.robot.actuator_ids[plan.joint_index]  # [A]
    steps = 0
    for row in np.concatenate([plan.positions, np.repeat(plan.positions[-1:], settle_steps, axis=0)]):
        data.ctrl[act] = row
        mujoco.mj_step(built.model, data, nstep=built.frame_skip)
        steps += 1
    mujoco.mj_forward(built.model, data)
    pos, quat = palm_pose(built, data)
    return ExecutionResult(
        pos_error=float(np.linalg.norm(pos - plan.target_pos)),
        rot_error=float(quat_angle(quat, plan.target_quat)),
        joint_error=float(np.max(np.abs(data.qpos[plan.qpos_adr] - plan.goal))),
        control_steps=steps,
    )


# ---------------------------------------------------------------------------------------- batched sim


def plan_worlds(sim, target: Mapping[str, Any], env_ids=None, **kwargs) -> list[PlanRecord]:
    """Plan ``target`` separately in each world ``env_ids`` of a :class:`~dexforge.sim.BatchSim`.

    Worlds differ after randomization, so each gets its own plan; failures are records, not exceptions.
    ``kwargs`` go to :func:`plan_stage` (``config``, ``ik_config``, ``ignore_objects``).
    """
    if sim.scene is None:
        raise PlanningError("motion planning needs a BatchSim built from a scene (BatchSim.from_scene)",
                            reason="bad_target")
    ids = range(sim.num_envs) if env_ids is None else [int(i) for i in np.asarray(env_ids).reshape(-1)]
    return [try_plan_stage(sim.scene, sim.world_data(i), target, **kwargs) for i in ids]


def execute_plan(
    sim, plan: MotionPlan | list[MotionPlan], env_ids=None, *, settle_steps: int = 20
) -> dict[str, np.ndarray]:
    """Run plan(s) on worlds ``env_ids`` of a :class:`~dexforge.sim.BatchSim` as arm joint targets.

    ``plan`` is one plan for every listed world or a list with one plan per world. The sim is switched to
    the ``arm`` control mode while the plans run (hand joints frozen where they are) and switched back to
    its previous mode afterwards; worlds not listed hold their targets. Shorter plans hold their goal
    until the longest ends, then all hold for ``settle_steps``. Returns per-world arrays ``[n]``:
    ``pos_error`` (m), ``rot_error`` (rad), ``joint_error`` (rad) and ``control_steps`` (total stepped).
    """
    ids = np.arange(sim.num_envs) if env_ids is None else np.asarray(env_ids, dtype=np.int64).reshape(-1)
    plans = list(plan) if isinstance(plan, list | tuple) else [plan] * len(ids)
    if len(plans) != len(ids):
        raise ValueError(f"got {len(plans)} plans for {len(ids)} worlds")
    if not plans:
        return {k: np.zeros(0) for k in ("pos_error", "rot_error", "joint_error", "control_steps")}
    arm = plans[0].joint_index
    prev_mode = sim.control.mode
    if prev_mode != "arm":
        sim.set_control_mode("arm")
    horizon = max(len(p.positions) for p in plans) + settle_steps
    for t in range(horizon):
        targets = sim.targets.copy()  # [N, J]
        for w, p in zip(ids, plans, strict=True):
            targets[w, arm] = p.positions[min(t, len(p.positions) - 1)]
        sim.set_joint_targets(targets)
        sim.step()
    if prev_mode != "arm":
        sim.set_control_mode(prev_mode)
    pos = sim.palm_pos[ids]  # [n, 3]
    quat = sim.palm_quat[ids]  # [n, 4]
    q = sim.robot_qpos[np.ix_(ids, arm)]  # [n, A]
    return {
        "pos_error": np.array([np.linalg.norm(pos[k] - p.target_pos) for k, p in enumerate(plans)]),
        "rot_error": np.array([float(quat_angle(quat[k], p.target_quat)) for k, p in enumerate(plans)]),
        "joint_error": np.array([float(np.max(np.abs(q[k] - p.goal))) for k, p in enumerate(plans)]),
        "control_steps": np.full(len(ids), horizon),
    }
