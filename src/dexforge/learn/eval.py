"""Rolling stages out: RL stages with a trained policy, motion-planning stages with the planner; batched,
from a pool of start states, with optional per-step recording (for datasets).

:func:`rollout_stage` runs each pool row once (in batches of N worlds) and returns per row whether the stage
succeeded, its end state, and the env steps it took. Chaining stages is composing these calls with the
successful end states as the next pool (``dexforge.recipes.gendexhand``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dexforge.learn.stage_env import StageEnv


@dataclass
class StageRollout:
    """Outcome of one stage run from M start states."""

    success: np.ndarray  # [M] bool
    end_states: np.ndarray  # [M, S]
    lengths: np.ndarray  # [M] control steps until success / failure / the limit
    env_steps: int
    """World-steps simulated (padding worlds of a last partial batch included)."""
    plan_failures: list[dict[str, Any]] = field(default_factory=list)
    """Motion-planning stages: the failed planning records (reason, message)."""
    traj: list[dict[str, np.ndarray]] | None = None
    """With ``record``: per row ``obs`` [T+1, D], ``targets`` [T, J], ``rewards`` [T], ``states`` [T+1, S]."""

    @property
    def success_rate(self) -> float:
        return float(self.success.mean()) if len(self.success) else 0.0


PLAN_TIME_LIMIT = 15.0
"""Wall-clock budget (s) of one OMPL plan in MP stages. OMPL's limit is wall time: on the 2-core CPU shared with
~15 runnable jobs the cabinet stand-off plan got 0.75 s of CPU in 14 s wall and failed at the default 5 s (it
needs ~0.9 s of CPU); the planner returns as soon as it has a path, so only impossible plans pay the full
budget (and with plan reuse, fresh plans are rare)."""


def zero_policy(action_dim: int) -> Callable[[np.ndarray], np.ndarray]:
    """A policy returning action 0 [N, A] for every observation: with a primitive prior, the prior alone."""

    def act(obs: np.ndarray) -> np.ndarray:
        return np.zeros((len(obs), action_dim))

    return act


def _batches(m: int, n: int):
    for s in range(0, m, n):
        rows = np.arange(s, min(s + n, m))
        yield rows, np.concatenate([rows, np.full(n - len(rows), rows[-1])]) if len(rows) < n else rows


def _base_obs(sim) -> np.ndarray:
    from dexforge.sim.gym_env import observe

    return observe(sim)


def rollout_stage(stage: StageEnv, pool: np.ndarray, *, policy: Callable[[np.ndarray], np.ndarray] | None = None,
                  plan_target: dict | list | None = None, record: bool = False,
                  plan_library: dict[str, Any] | None = None) -> StageRollout:
    """Run the stage once from every row of ``pool`` [M, S] with ``policy`` (RL) or ``plan_target`` (MP: a
    stage target dict or a list of :class:`~dexforge.control.segments.PlanSegment`).

    ``plan_library``: per segment name a :class:`~dexforge.learn.plan_reuse.PlanLibrary` (created on first
    use, kept by the caller across calls) so randomized worlds reuse shifted plans; None plans every distinct
    start state from scratch."""
    sim, n = stage.sim, stage.num_envs
    m = len(pool)
    stage.start_states = np.asarray(pool, dtype=np.float64)
    success = np.zeros(m, dtype=bool)
    ends = np.zeros((m, pool.shape[1]))
    lengths = np.zeros(m, dtype=np.int64)
    steps = 0
    failures: list[dict[str, Any]] = []
    trajs: list[dict[str, np.ndarray]] | None = [dict() for _ in range(m)] if record else None
    for rows, padded in _batches(m, n):
        stage.reset_worlds(np.arange(n), padded)
        k = len(rows)
        rec_obs, rec_tgt, rec_rew, rec_st = [], [], [], []
        if record:
            rec_obs.append(_base_obs(sim)[:k])
            rec_st.append(sim.get_state()[:k])
        if plan_target is not None:
            grip = _start_targets(stage, padded)
            ok, nsteps, fails = _run_plans(stage, plan_target, record, (rec_obs, rec_tgt, rec_rew, rec_st), k,
                                           grip=grip, library=plan_library)
            failures += fails
            s, f = stage.evaluate()
            succ = s & ok
            done_len = np.full(n, nsteps)
            steps += nsteps * n
        else:
            alive = np.ones(n, dtype=bool)
            succ = np.zeros(n, dtype=bool)
            done_len = np.full(n, stage.episode_steps)
            obs = stage.observe()
            end_rows = np.zeros((n, pool.shape[1]))
            for t in range(stage.episode_steps):
                a = np.asarray(policy(obs), dtype=np.float64).reshape(n, -1)
                a[~alive] = 0.0  # finished worlds hold their targets
                obs, rew, term, trunc, s, _, _ = stage.step(a, auto_reset=False)
                steps += int(alive.sum())
                if record:
                    rec_obs.append(_base_obs(sim)[:k])
                    rec_tgt.append(sim.robot_qpos_target[:k])
                    rec_rew.append(rew[:k])
                    rec_st.append(sim.get_state()[:k])
                newly = alive & (term | trunc)
                succ[newly] = s[newly]
                done_len[newly] = t + 1
                if newly.any():
                    end_rows[newly] = sim.get_state()[newly]  # the state the episode ended in
                alive &= ~newly
                if not alive.any():
                    break
            stage.finished.clear()
        states = sim.get_state()
        if plan_target is None:
            states[~alive] = end_rows[~alive]
        success[rows] = succ[:k]
        ends[rows] = states[:k]
        lengths[rows] = done_len[:k]
        if record:
            for j, r in enumerate(rows):
                T = int(done_len[j])
                trajs[r] = {"obs": np.stack([o[j] for o in rec_obs])[: T + 1],
                            "targets": np.stack([x[j] for x in rec_tgt])[:T] if rec_tgt else np.zeros((0, 0)),
                            "rewards": np.asarray([x[j] for x in rec_rew])[:T],
                            "states": np.stack([x[j] for x in rec_st])[: T + 1]}
    return StageRollout(success, ends, lengths, steps, failures, trajs)


def _segments(target) -> list:
    """Plan segments of an MP stage: a list of :class:`~dexforge.control.segments.PlanSegment`, or one stage
    target dict (planned as in :func:`~dexforge.control.motion_planning.plan_stage`)."""
    if isinstance(target, list):
        return target
    from dexforge.control.segments import PlanSegment
    from dexforge.control.targets import resolve_target_pose

    return [PlanSegment(lambda sim, w: resolve_target_pose(sim.scene, sim.world_data(w), target),
                        list(target.get("ignore_objects", ())), "goal")]


def _start_targets(stage: StageEnv, rows: np.ndarray) -> np.ndarray | None:
    """Joint targets [N, J] the start states ``rows`` were recorded with (their ``ctrl``: e.g. the grasp's
    closing targets), which :meth:`StageEnv.reset_worlds` replaced by the measured angles of frozen joints."""
    if stage.start_states is None:
        return None
    from dexforge.learn.stage_env import refreeze

    sim = stage.sim
    ids = np.arange(stage.num_envs)
    sim.set_state(stage.start_states[rows], ids)
    grip = sim.targets.copy()  # [N, J]
    refreeze(sim, ids)  # the same state and freeze reset_worlds left
    stage.view.refresh()
    return grip


def _run_plans(stage: StageEnv, target, record: bool, bufs, k: int, settle_steps: int = 10,
               grip: np.ndarray | None = None, library: dict[str, Any] | None = None):
    """Plan each segment per world (one plan per distinct state; with ``library``, shifted stored plans
    where they fit) and execute them together, segment after segment; a world whose plan fails stops there.
    ``grip`` [N, J]: the start states' own joint targets (segments with ``squeeze`` tighten these). Returns
    (ok [N], control steps, failure records)."""
    from dexforge.control.motion_planning import PlannerConfig, PlanningError, describe_target, plan_to_pose
    from dexforge.learn.plan_reuse import PlanLibrary

    sim, n = stage.sim, stage.num_envs
    ok, failures, total = np.ones(n, dtype=bool), [], 0
    obs_b, tgt_b, rew_b, st_b = bufs
    for si, seg in enumerate(_segments(target)):
        if getattr(seg, "cartesian", False):
            total += _run_cartesian(stage, seg, ok, record, bufs, k)
            continue
        lib = None
        if library is not None:
            lib = library.setdefault(f"{si}:{seg.name}", PlanLibrary())
        cache: dict[bytes, Any] = {}
        plans: dict[int, Any] = {}
        qpos = sim.robot_qpos
        for w in np.flatnonzero(ok):
            key = np.round(np.concatenate([qpos[w], *[sim.object_pos(o)[w] for o in sim.object_names]]), 3).tobytes()
            if key not in cache:
                desc = f"{seg.name}: " + (describe_target(target) if isinstance(target, dict) else "stage goal")
                try:
                    pos, quat = seg.goal(sim, int(w))
                    speed = getattr(seg, "max_joint_speed", None)
                    pcfg = PlannerConfig(time_limit=PLAN_TIME_LIMIT)
                    if speed is not None:
                        pcfg.max_joint_speed = float(speed)
                    plan_fn = plan_to_pose if lib is None else lib.plan
                    cache[key] = plan_fn(sim.scene, sim.world_data(int(w)), pos, quat,
                                         ignore_objects=seg.ignore_objects, target_desc=desc, config=pcfg)
                except PlanningError as exc:
                    cache[key] = {"success": False, "segment": seg.name, "reason": exc.reason, "message": str(exc)}
            rec = cache[key]
            if isinstance(rec, dict):
                ok[w] = False
                failures.append(rec)
            else:
                plans[int(w)] = rec
        if not plans:
            break
        arm = next(iter(plans.values())).joint_index
        prev = sim.control.mode
        sim.set_control_mode("both")  # the arm follows the plan; the hand servos hold their targets (a grip
        # keeps squeezing; freezing the fingers at their measured angles would let a held object slip)
        pre = int(getattr(seg, "pre_steps", 0))
        horizon = max(len(p.positions) for p in plans.values()) + settle_steps + pre
        hand0, closed, hand = sim.targets.copy(), None, None
        if getattr(seg, "squeeze_point", None) is not None:
            from dexforge.control.primitives import PrimitiveConfig, closing_posture

            pc = PrimitiveConfig()
            hand = np.setdiff1d(sim.layout.groups.get("hand", np.zeros(0, np.int64)),
                                sim.layout.groups.get("wrist", np.zeros(0, np.int64)))
            closed = closing_posture(sim, seg.squeeze_point(sim), pc.closure)  # [N, J]
        squeezed = None
        if float(getattr(seg, "squeeze", 0.0)) > 0.0:
            from dexforge.control.primitives import squeeze_posture

            base = grip if grip is not None else sim.robot_qpos
            squeezed = squeeze_posture(sim, base, float(seg.squeeze))  # [N, J]
            hand = squeezed_joints(sim)  # noqa: F841 - used below
        for t in range(horizon):
            targets = sim.targets.copy()
            if squeezed is not None:
                u = min((t + 1) / max(pre, 1), 1.0)
                rows = np.asarray(list(plans), dtype=np.int64)
                targets[np.ix_(rows, hand)] = (hand0 + u * (squeezed - hand0))[np.ix_(rows, hand)]
            for w, p in plans.items():
                targets[w, arm] = p.positions[min(max(t - pre, 0), len(p.positions) - 1)]
            if closed is not None:
                u = min((t + 1) / pc.close_steps, 1.0)
                rows = np.asarray(list(plans), dtype=np.int64)
                targets[np.ix_(rows, hand)] = (hand0 + u * (closed - hand0))[np.ix_(rows, hand)]
            sim.set_joint_targets(targets)
            sim.step()
            if record:
                stage.view.refresh()
                rew, _ = stage.reward(np.zeros((n, stage.action_dim)))
                obs_b.append(_base_obs(sim)[:k])
                tgt_b.append(sim.robot_qpos_target[:k])
                rew_b.append(rew[:k])
                st_b.append(sim.get_state()[:k])
        sim.set_control_mode(prev)
        total += horizon
    stage.view.refresh()
    return ok, total, failures


def squeezed_joints(sim) -> np.ndarray:
    """Hand joints a grip squeezes: the ``hand`` group without the wrist."""
    return np.setdiff1d(sim.layout.groups.get("hand", np.zeros(0, np.int64)),
                        sim.layout.groups.get("wrist", np.zeros(0, np.int64)))


def _record_step(stage: StageEnv, bufs, k: int) -> None:
    sim = stage.sim
    obs_b, tgt_b, rew_b, st_b = bufs
    stage.view.refresh()
    rew, _ = stage.reward(np.zeros((stage.num_envs, stage.action_dim)))
    obs_b.append(_base_obs(sim)[:k])
    tgt_b.append(sim.robot_qpos_target[:k])
    rew_b.append(rew[:k])
    st_b.append(sim.get_state()[:k])


def _run_cartesian(stage: StageEnv, seg, ok: np.ndarray, record: bool, bufs, k: int) -> int:
    """A straight palm line to ``seg.goal`` tracked by the palm controller (hand targets held) on the worlds
    still ``ok`` [N]; the others hold. Returns the control steps taken."""
    from dexforge.control.primitives import Approach, PrimitiveConfig

    sim, n = stage.sim, stage.num_envs
    steps = int(getattr(seg, "cartesian_steps", 40))
    line = max(1, int(0.6 * steps))
    pc = PrimitiveConfig(move_steps=line, integral=0.15)
    prim = Approach(sim, pc)
    ids = np.arange(n)
    prim.reset(ids)
    pos, quat = sim.palm_pos.copy(), sim.palm_quat.copy()
    for w in np.flatnonzero(ok):
        pos[w], quat[w] = seg.goal(sim, int(w))
    prim.set_goal(pos, quat, ids)
    prev = sim.control.mode
    sim.set_control_mode("both")
    hold = sim.targets.copy()
    for _ in range(steps):
        tg = prim.targets()
        tg[~ok] = hold[~ok]
        sim.set_joint_targets(tg)
        sim.step()
        if record:
            _record_step(stage, bufs, k)
    sim.set_control_mode(prev)
    return steps
