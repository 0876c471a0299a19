"""Chaining: run every stage of a task from scene resets, each stage starting from the previous stage's
successful end states; per-stage and task success (evaluation, collection and the report's rollout use it)."""

from __future__ import annotations

from typing import Any

import numpy as np

from dexforge.recipes.gendexhand import PolicyError, TaskRunner


def chain(runner: TaskRunner, episodes: int, *, record: bool = False, zero_residual: bool = False,
          reset_offset: int = 0) -> dict[str, Any]:
    """Run the whole chain from ``episodes`` scene resets; per-stage and task success.

    ``zero_residual``: RL stages act with action 0 (with the default prior: the primitive alone) instead of
    their trained policy. ``reset_offset``: first reset seed offset (distinct worlds per collection batch).
    """
    from dexforge.learn.eval import rollout_stage, zero_policy
    from dexforge.learn.train import StagePolicy

    pool = runner._reset_pool(episodes, offset=reset_offset)
    alive = np.arange(episodes)  # episode id of each pool row
    per_stage, env_steps = [], 0
    trajs: dict[int, list[dict[str, np.ndarray]]] = {i: [] for i in range(episodes)}
    for k, rs in enumerate(runner.stages):
        if len(pool) == 0:
            per_stage.append({"stage": rs.name, "entered": 0, "succeeded": 0, "success_rate": 0.0})
            continue
        env = runner.stage_env(k, pool)
        if rs.method == "RL":
            if zero_residual:
                pol = zero_policy(env.action_dim)
            elif not (runner.stage_dir(k) / "model.zip").is_file():
                raise PolicyError(f"stage {k} ({rs.name}) has no trained model; run `dexforge train` first")
            else:
                pol = StagePolicy(runner.stage_dir(k))
            ro = rollout_stage(env, pool, policy=pol, record=record)
        else:
            ro = rollout_stage(env, pool, plan_target=runner.plan_for(k), record=record,
                               plan_library=runner.plan_library(k))
        env_steps += ro.env_steps
        per_stage.append({"stage": rs.name, "method": rs.method, "entered": int(len(pool)),
                          "succeeded": int(ro.success.sum()), "success_rate": round(ro.success_rate, 4)})
        if record and ro.traj is not None:
            for r, ep in enumerate(alive):
                trajs[int(ep)].append(ro.traj[r])
        pool, alive = ro.end_states[ro.success], alive[ro.success]
    out = {"episodes": int(episodes), "success_rate": round(len(alive) / max(episodes, 1), 4),
           "per_stage": per_stage, "env_steps": int(env_steps)}
    if record:
        out["_trajs"] = {int(e): trajs[int(e)] for e in alive}
    return out

