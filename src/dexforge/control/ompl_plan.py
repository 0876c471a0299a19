"""OMPL 2.x joint-space planning for the arm: a seeded geometric plan, deterministic simplification, and the
time parameterisation of its waypoints at the control rate (used by :mod:`dexforge.control.motion_planning`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dexforge.errors import require

if TYPE_CHECKING:
    from dexforge.control.collision import CollisionChecker
    from dexforge.control.plan_types import PlannerConfig


def seed_ompl(ou, seed: int | None) -> None:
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


def ompl_plan(start: np.ndarray, goal: np.ndarray, bounds: np.ndarray, checker: CollisionChecker,
               cfg: PlannerConfig, dt: float) -> np.ndarray | None:
    """OMPL geometric plan from start [A] to goal [A]; returns the simplified waypoints [K, A] or None."""
    ob = require("ompl.base", "planning")
    og = require("ompl.geometric", "planning")
    ou = require("ompl.util", "planning")
    seed_ompl(ou, cfg.seed)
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
