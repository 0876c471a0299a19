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
from dataclasses import dataclass, field
from typing import Any, Literal

import mujoco
import numpy as np

from dexforge.control.collision import CollisionChecker
from dexforge.control.targets import resolve_target_pose
from dexforge.errors import DexforgeError, require
from dexforge.utils.quat import quat_angle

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
    dadr = set(built.robot.dof_adr[arm].tolist())
    bounds = joint_bounds(built, arm, 2 * np.pi)
    frozen = [i for i in range(model.nv) if i not in dadr]
    site = model.site(built.robot.palm_site_id).name
    task = mink.FrameTask(site, "site", position_cost=cfg.position_cost, orientation_cost=cfg.orientation_cost,
                          lm_damping=cfg.lm_damping)
    quat = np.asarray(target_quat, dtype=float) / np.linalg.norm(target_quat)
    task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(wxyz=quat), np.asarray(target_pos, dtype=float)))
    posture = mink.PostureTask(model, cost=cfg.posture_cost)
    limits = [mink.ConfigurationLimit(model)]
    constraints = [mink.DofFreezingTask(model, dof_indices=frozen)] if frozen else []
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
        pos_err = rot_err = np.inf
        for _ in range(cfg.max_iters):
            iters_total += 1
            prev = pos_err + rot_err
            pos_err, rot_err = _pose_error(conf.data, built.robot.palm_site_id, target_pos, quat)
            if pos_err <= cfg.pos_tol * 0.5 and rot_err <= cfg.rot_tol * 0.5:
                break
            if abs(prev - (pos_err + rot_err)) < 1e-6:  # stalled (at a limit or out of reach)
                break
            vel = mink.solve_ik(conf, [task, posture], dt=1.0, solver="daqp", damping=1e-6, limits=limits,
                                constraints=constraints)
            conf.integrate_inplace(vel, 1.0)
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


# ---------------------------------------------------------------------------------------------- planning


def _seed_ompl(ou, seed: int | None) -> None:
    """Re-seed OMPL's seed generator so the RNGs this plan creates (planner, samplers, simplifier) repeat.

    ``RNG.setSeed`` after the first random number logs "Changing seed now will not lead to deterministic
    sampling" but still re-seeds the generator that seeds every new RNG instance; the plan's RNGs are all
    created after this call, so the plan is reproducible (checked in tests/test_motion_planning.py). The
    message is silenced here. OMPL seeds must be > 0.
    """
    if seed is None:
        ou.setLogLevel(ou.LOG_ERROR)
        return
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(seed) + 1)
    ou.setLogLevel(ou.LOG_ERROR)


def _ompl_plan(start: np.ndarray, goal: np.ndarray, bounds: np.ndarray, checker: CollisionChecker,
               cfg: PlannerConfig, dt: float) -> np.ndarray | None:
    """OMPL geometric plan from start [A] to goal [A]; returns the simplified waypoints [K, A] or None."""
    ob = require("ompl.base", "planning")
    og = require("ompl.geometric", "planning")
    ou = require("ompl.util", "planning")
    _seed_ompl(ou, cfg.seed)
    dim = len(start)
    space = ob.RealVectorStateSpace(dim)
    b = ob.RealVectorBounds(dim)
    for i in range(dim):
        b.setLow(i, float(bounds[i, 0]))
        b.setHigh(i, float(bounds[i, 1]))
    space.setBounds(b)
    ss = og.SimpleSetup(space)

    def valid(state) -> bool:
        return checker.is_valid(np.fromiter((state[i] for i in range(dim)), dtype=float, count=dim))

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    # OMPL checks motions every resolution * max extent (Euclidean); make that <= check_step per joint.
    si.setStateValidityCheckingResolution(min(0.5, cfg.check_step / space.getMaximumExtent()))
    s, g = space.allocState(), space.allocState()
    for i in range(dim):
        s[i], g[i] = float(start[i]), float(goal[i])
    ss.setStartAndGoalStates(s, g)
    planner = getattr(og, cfg.planner)(si)
    if cfg.range is not None and hasattr(planner, "setRange"):
        planner.setRange(float(cfg.range))
    ss.setPlanner(planner)

    def executable(w: np.ndarray) -> bool:  # the segments and the sampled trajectory (which cuts corners)
        return checker.path_valid(w, step=cfg.check_step) and checker.path_valid(
            np.concatenate([w[:1], time_parameterize(w, dt, cfg.max_joint_speed)]), cfg.check_step)

    for _ in range(max(int(cfg.plan_attempts), 1)):
        status = ss.solve(float(cfg.time_limit))
        if not bool(status) or not ss.haveExactSolutionPath():
            return None
        waypoints = _simplify(og.PathSimplifier(si), ss.getSolutionPath(), dim, executable)
        if waypoints is not None:
            return waypoints
        ss.clear()  # the path grazes an obstacle between OMPL's samples: plan again (same RNG stream)
    return None


def _simplify(simplifier, path, dim: int, valid) -> np.ndarray | None:
    """Simplify ``path`` in place with OMPL's ``simplifyMax`` and return the waypoints [K, A] that pass
    ``valid`` (the simplified path, else the raw one, else None).

    ``simplifySolution(t)`` loops until a wall-clock budget runs out, so under CPU load it stops at other
    iterations and returns other paths for the same seed; ``simplifyMax`` runs its passes until they stop
    improving, so a seeded plan is the same path however loaded the CPU is. ``valid`` is our finer check
    (segments and the time-sampled trajectory, which cuts corners), stricter than OMPL's motion check."""

    def waypoints() -> np.ndarray:
        return np.array([[path.getState(k)[i] for i in range(dim)] for k in range(path.getStateCount())])

    raw = waypoints()
    simplifier.simplifyMax(path)
    for w in (waypoints(), raw):
        if valid(w):
            return w
    return None


def time_parameterize(waypoints: np.ndarray, dt: float, max_speed: float) -> np.ndarray:
    """Sample the piecewise-linear path ``waypoints`` [K, A] at period ``dt`` -> positions [T, A].

    The path parameter follows a quintic ease (zero velocity and acceleration at both ends) whose peak
    joint speed is ``max_speed`` (rad/s, max over joints). The last row equals the last waypoint.
    """
    w = np.asarray(waypoints, dtype=float)
    seg = np.max(np.abs(np.diff(w, axis=0)), axis=1) if len(w) > 1 else np.zeros(0)  # [K-1] max-norm lengths
    cum = np.concatenate([[0.0], np.cumsum(seg)])  # [K]
    total = float(cum[-1])
    if total < 1e-9:
        return w[-1:].copy()
    duration = 1.875 * total / max_speed  # quintic ease peaks at 1.875x its mean speed
    n = max(1, int(np.ceil(duration / dt)))
    tau = np.minimum(np.arange(1, n + 1) * dt / duration, 1.0)  # [T]
    s = total * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)  # [T]
    out = np.stack([np.interp(s, cum, w[:, j]) for j in range(w.shape[1])], axis=1)  # [T, A]
    out[-1] = w[-1]
    return out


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
        waypoints = _ompl_plan(start, goal, bounds, checker, cfg, dt)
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
