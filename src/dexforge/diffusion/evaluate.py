"""Receding-horizon evaluation: success rate over seeds × tries, ghost-state L2, control frequency."""

from __future__ import annotations

import time

import numpy as np
import torch

from dexforge.diffusion.envs import (
    goal_difference,
    goal_quantity,
    make_env,
    obs_to_state,
    reset_episode,
    task_success,
)
from dexforge.diffusion.planner import Planner


def run_episode(planner: Planner, task, env, seed: int) -> dict:
    """One episode; returns success, ghost L2 (or None), executed steps, wall time and the final goal value
    (K = 1: the goal quantity itself, e.g. the hinge angle; K > 1: the norm of the remaining goal error)."""
    if planner.env != task.env:
        from dexforge.errors import ConfigError

        raise ConfigError(f"the run was trained on '{planner.env}' but task '{task.name}' is a '{task.env}' task",
                          path="--task")
    gen = torch.Generator().manual_seed(seed)
    s, goal = reset_episode(env, task, seed)
    std = planner.snorm.std.numpy()
    ghosts, steps, info = [], 0, {}
    t0 = time.perf_counter()
    while steps < task.episode_steps:
        acts, pred = planner.plan(s, task, generator=gen, goal=goal)
        n = min(planner.cfg.replan or task.replan, planner.H - 1, task.episode_steps - steps)
        for k in range(n):
            a = acts[k] if acts is not None else planner.inverse_action(s, pred[k + 1])
            obs, _, term, trunc, info = env.step(a)
            s = obs_to_state(task.env, obs)
            steps += 1
            if pred is not None:
                ghosts.append(float(np.linalg.norm((pred[k + 1] - s) / std)))
            if term:
                break
        if term:
            break
    wall = time.perf_counter() - t0
    q = goal_quantity(task.env, np.asarray(s, dtype=np.float64))  # [K]
    final = float(q[0]) if len(q) == 1 else float(np.linalg.norm(goal_difference(task.env, goal, q)))
    return {"success": task_success(task, env, info), "ghost_l2": float(np.mean(ghosts)) if ghosts else None,
            "steps": steps, "wall_s": wall, "final_goal_value": final}


def evaluate(planner: Planner, task, seeds: int = 5, tries: int = 1, seed0: int = 1000,
             keep_episodes: bool = False) -> dict:
    """Success over ``seeds`` × ``tries`` episodes (the paper: 10 × 3), as the CLI's JSON record
    (``success_std_over_tries``: std over the tries of the per-try success rate, the paper's ±; ``t_end``:
    Unix time at the end, so a wall window can be matched against outside pauses; with ``keep_episodes``
    also per-episode ``episode_success`` and ``episode_wall_s``)."""
    torch.set_num_threads(1)
    env = make_env(task.env, max_episode_steps=task.episode_steps)
    eps = [run_episode(planner, task, env, seed0 + 97 * i + j) for i in range(seeds) for j in range(tries)]
    env.close()
    per_try = [np.mean([e["success"] for e in eps[j::tries]]) for j in range(tries)]
    ghosts = [e["ghost_l2"] for e in eps if e["ghost_l2"] is not None]
    steps, wall = sum(e["steps"] for e in eps), sum(e["wall_s"] for e in eps)
    return {"task": task.name, "method": planner.method, "success_rate": float(np.mean([e["success"] for e in eps])),
            "success_std_over_tries": float(np.std(per_try)), "ghost_l2": float(np.mean(ghosts)) if ghosts else None,
            "control_hz": steps / wall, "episodes": len(eps), "steps": steps, "wall_s": wall,
            "final_goal_values": [round(e["final_goal_value"], 3) for e in eps],
            **({"episode_success": [bool(e["success"]) for e in eps],
                "episode_wall_s": [round(e["wall_s"], 3) for e in eps]} if keep_episodes else {}),
            "t_end": time.time()}
