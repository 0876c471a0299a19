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

from dexforge.learn.ppo import StageEnv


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


def _batches(m: int, n: int):
    for s in range(0, m, n):
        rows = np.arange(s, min(s + n, m))
        yield rows, np.concatenate([rows, np.full(n - len(rows), rows[-1])]) if len(rows) < n else rows


def _base_obs(sim) -> np.ndarray:
    from dexforge.sim.gym_env import observe

    return observe(sim)


def rollout_stage(stage: StageEnv, pool: np.ndarray, *, policy: Callable[[np.ndarray], np.ndarray] | None = None,
                  plan_target: dict | None = None, record: bool = False) -> StageRollout:
    """Run the stage once from every row of ``pool`` [M, S] with ``policy`` (RL) or ``plan_target`` (MP)."""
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
            ok, nsteps, fails = _run_plans(stage, plan_target, record, (rec_obs, rec_tgt, rec_rew, rec_st), k)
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
                alive &= ~newly
                if not alive.any():
                    break
            stage.finished.clear()
        states = sim.get_state()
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


def _run_plans(stage: StageEnv, target: dict, record: bool, bufs, k: int):
    """Plan per world (one plan per distinct start), execute all together; returns (ok [N], steps, failures)."""
    from dexforge.control.motion_planning import execute_plan, plan_worlds

    sim, n = stage.sim, stage.num_envs
    keys: dict[bytes, Any] = {}
    plans, ok, failures = [], np.zeros(n, dtype=bool), []
    qpos = sim.robot_qpos
    for w in range(n):
        key = np.round(np.concatenate([qpos[w], *[sim.object_pos(o)[w] for o in sim.object_names]]), 3).tobytes()
        if key not in keys:
            keys[key] = plan_worlds(sim, target, env_ids=[w])[0]
        rec = keys[key]
        if rec.success:
            plans.append(rec.plan)
            ok[w] = True
        else:
            plans.append(None)
            failures.append(rec.as_dict())
    ids = np.flatnonzero(ok)
    if len(ids) == 0:
        return ok, 0, failures
    if not record:
        res = execute_plan(sim, [plans[w] for w in ids], env_ids=ids)
        return ok, int(res["control_steps"][0]), failures
    # recorded execution: step the plan rows one control step at a time
    obs_b, tgt_b, rew_b, st_b = bufs
    arm = plans[ids[0]].joint_index
    prev = sim.control.mode
    sim.set_control_mode("arm")
    horizon = max(len(plans[w].positions) for w in ids) + 20
    for t in range(horizon):
        targets = sim.targets.copy()
        for w in ids:
            p = plans[w]
            targets[w, arm] = p.positions[min(t, len(p.positions) - 1)]
        sim.set_joint_targets(targets)
        sim.step()
        stage.view.refresh()
        rew, _ = stage.reward(np.zeros((n, stage.action_dim)))
        obs_b.append(_base_obs(sim)[:k])
        tgt_b.append(sim.robot_qpos_target[:k])
        rew_b.append(rew[:k])
        st_b.append(sim.get_state()[:k])
    sim.set_control_mode(prev)
    stage.view.refresh()
    return ok, horizon, failures
