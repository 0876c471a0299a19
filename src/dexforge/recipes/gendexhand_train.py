"""Stage running: every stage of a task in order -- code, motion planning or PPO, the pool rollout that
produces the next stage's start states -- with progress lines, the prior-alone baseline of every RL stage on
the same worlds, and a stop that names the stage, the reason and what to try when a stage succeeds nowhere.

Per RL stage ``stage.json`` / ``metrics.json`` hold ``prior_success_rate`` (zero residual: the primitive
alone), ``pool_success_rate`` (after PPO), and ``rl_gain`` = their difference, on the same start worlds.
"""

from __future__ import annotations

import time
from collections import Counter
from typing import Any

import numpy as np

from dexforge.recipes.gendexhand import StageFailedError, TaskRunner
from dexforge.rewards.codegen import load_stage_functions
from dexforge.utils.io import atomic_write_json


def _plan_reason(failures: list[dict[str, Any]], tried: int) -> str:
    reasons = Counter(f"{r.get('segment', '?')}: {r.get('reason', 'failed')}" for r in failures)
    top = "; ".join(f"{n}x {why}" for why, n in reasons.most_common(3))
    return f"no executable plan in {tried} start worlds ({top or 'plans ran but the stage test failed'})"


def failure_hint(runner: TaskRunner, k: int, row: dict[str, Any]) -> tuple[str, str]:
    """(reason, what to try) for stage ``k`` that succeeded nowhere."""
    rs, sdir = runner.stages[k], runner.stage_dir(k)
    m = row.get("pool_episodes", 0)
    if rs.method != "RL":
        reason = _plan_reason(row.get("plan_failures", []), m)
        hint = ("move or rotate the target object toward the robot (edit task.yaml, then `dexforge refine "
                f"{runner.task_dir}`), or check the stage target in task.yaml; plans: {sdir}")
        return reason, hint
    prior = row.get("prior_success_rate")
    reason = (f"the trained policy succeeded in 0/{m} worlds"
              + (f", the prior alone in {round(prior * m)}/{m}" if prior is not None else " (no prior)"))
    hint = (f"a larger --timesteps (now {runner.opts.timesteps}), --prior tuned / generic (now "
            f"{runner.opts.prior}), or check the success sentence and evaluate.py in {sdir}")
    return reason, hint


def train_stages(runner: TaskRunner) -> dict[str, Any]:
    """Every stage of ``runner`` in order; raises :class:`~dexforge.recipes.gendexhand.StageFailedError` (after
    writing ``metrics.json``) when a stage's pool succeeds in no world."""
    from dexforge.learn.eval import rollout_stage, zero_policy
    from dexforge.learn.train import StagePolicy, train_stage

    opts = runner.opts
    t0 = time.perf_counter()
    rows, total_steps = [], 0
    steps_per_stage = opts.timesteps * (len(runner.cfg.stages) if opts.mode == "no_subgoal" else 1)
    n_st = len(runner.stages)
    for k, rs in enumerate(runner.stages):
        tag = f"stage {k + 1}/{n_st} {rs.name} [{rs.method}, {rs.control_mode}]"
        sdir = runner.stage_dir(k)
        pool = runner.start_pool(k)
        runner.log(f"{tag}: reward/success/observation code")
        code = runner.generate_code(k, pool)
        fns = load_stage_functions(code, opts.weights.get(rs.name))
        env = runner.stage_env(k, pool, fns)
        row: dict[str, Any] = {"stage": rs.name, "action": rs.facts.action, "method": rs.method,
                               "control_mode": rs.control_mode, "action_type": runner.sim.control.action_type}
        train_steps = 0
        if rs.method == "RL":
            runner.log(f"{tag}: PPO for {steps_per_stage} env steps on {runner.sim.num_envs} worlds "
                       f"(prior: {opts.prior})")
            res = train_stage(env, sdir, timesteps=steps_per_stage, cfg=opts.ppo, resume=opts.resume,
                              seed=opts.seed + k, progress=opts.progress,
                              checkpoint_every=max(steps_per_stage // 4, 1))
            train_steps = res.new_timesteps
            row.update(timesteps=res.timesteps, train_seconds=round(res.seconds, 1))
            if res.best is not None and res.best["use_best"]:
                row["policy_env_steps"] = int(res.best["env_steps"])  # the iterate evaluated and chained
                runner.log(f"{tag}: training success fell from {res.best['success_rate']:.2f} to "
                           f"{res.best['final_success_rate']}: the policy is the iterate at "
                           f"{row['policy_env_steps']} env steps")
        m = max(opts.pool_episodes, 1)
        pool_in = runner._reset_pool(m) if pool is None else pool[np.arange(m) % len(pool)]
        env = runner.stage_env(k, pool_in, fns)
        extra_steps = 0
        if rs.method == "RL":
            if opts.prior != "none":
                runner.log(f"{tag}: prior alone (zero residual) on {m} start worlds")
                base = rollout_stage(env, pool_in, policy=zero_policy(env.action_dim))
                extra_steps += base.env_steps
                row["prior_success_rate"] = round(base.success_rate, 4)
                env = runner.stage_env(k, pool_in, fns)
            runner.log(f"{tag}: trained policy on the same {m} start worlds")
            ro = rollout_stage(env, pool_in, policy=StagePolicy(sdir))
        else:
            runner.log(f"{tag}: planning and executing on {m} start worlds")
            ro = rollout_stage(env, pool_in, plan_target=runner.plan_for(k), plan_library=runner.plan_library(k))
            row["plan_failures"] = ro.plan_failures[:3]
        ends = ro.end_states[ro.success]
        sdir.mkdir(parents=True, exist_ok=True)
        np.save(sdir / "end_states.npy", ends)
        total_steps += train_steps + ro.env_steps + extra_steps
        row.update(pool_episodes=m, pool_success_rate=round(ro.success_rate, 4), pool_successes=int(ro.success.sum()),
                   env_steps=train_steps + ro.env_steps + extra_steps)
        if "prior_success_rate" in row:
            row["rl_gain"] = round(row["pool_success_rate"] - row["prior_success_rate"], 4)
        runner.log(f"{tag}: success {row['pool_successes']}/{m}"
                   + (f" (prior alone {row['prior_success_rate']:.2f})" if "prior_success_rate" in row else ""))
        atomic_write_json(sdir / "stage.json", row)
        rows.append(row)
        if len(ends) == 0:
            reason, hint = failure_hint(runner, k, row)
            row.update(chain_broken=True, reason=reason, hint=hint)
            _write(runner, rows, total_steps, t0, stopped={"stage": rs.name, "reason": reason, "hint": hint})
            runner.log(f"{tag}: STOP -- {reason}; try: {hint}")
            raise StageFailedError(rs.name, reason, hint)
    return _write(runner, rows, total_steps, t0)


def rl_share(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per RL stage: success of the prior alone (zero residual) and after PPO on the same start worlds, and
    which did the work (``prior``: PPO added nothing; ``PPO``: the prior alone failed everywhere; ``both``)."""
    out = []
    for r in rows:
        if r.get("method") != "RL" or "prior_success_rate" not in r:
            continue
        p, t = float(r["prior_success_rate"]), float(r["pool_success_rate"])
        who = "PPO" if p == 0.0 and t > 0.0 else ("prior" if t <= p else "both")
        out.append({"stage": r["stage"], "worlds": r.get("pool_episodes"), "prior alone": p, "after PPO": t,
                    "gain": round(t - p, 4), "did the work": who})
    return out


def _write(runner: TaskRunner, rows, total_steps: int, t0: float, stopped: dict | None = None) -> dict[str, Any]:
    metrics = {"mode": runner.opts.mode, "prior": runner.opts.prior, "stages": rows, "train_env_steps": total_steps,
               "train_seconds": round(time.perf_counter() - t0, 1),
               "completed_stages": sum(1 for r in rows if r["pool_successes"] > 0), "num_stages": len(runner.stages)}
    metrics["rl_share"] = rl_share(rows)
    if stopped is not None:
        metrics["stopped"] = stopped
    runner._update_metrics(train=metrics)
    return metrics
