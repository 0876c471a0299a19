"""Policy-generation benchmark (GenDexHand Figure 4 on this CPU): the three reference tasks under the four
modes with a fixed PPO budget per RL stage; success rate and env steps to reach N successes.

    python bench/bench_policy.py --timesteps 256 --num-envs 64 --n-success 8 --n-success-mp 1000 --out bench_policy.json

Tasks come from ``dexforge generate`` (heuristic backend) for each instruction; with ``--randomize`` (default)
a task whose ``randomization`` is all zero gets the bench's explicit one (object_pos 0.015 m, object_yaw
0.15 rad, robot_qpos 0.01 rad), so the worlds differ and rates are rates. Env steps count training, the
start-pool rollouts of every stage and the chained rollouts counting successes. ``motion_planning`` rows
collect ``--n-success-mp`` successful trajectories into a Minari dataset (``TaskRunner.collect``, batches of
``--collect-batch`` episodes, fresh resets each) and report env steps and wall time to that N; the other
modes chain ``2 x --n-success`` episodes (their small budget).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

BENCH_RANDOMIZATION = {"object_pos": 0.015, "object_yaw": 0.15, "robot_qpos": 0.01}
"""Explicit randomization for tasks generated without one."""

TASKS = {"open_cabinet": "open the cabinet door", "pick_bottle": "pick up the bottle",
         "apple_in_bowl": "put the apple in the bowl"}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--timesteps", type=int, default=20_000)
    ap.add_argument("--num-envs", type=int, default=32)
    ap.add_argument("--n-success", type=int, default=32)
    ap.add_argument("--n-success-mp", type=int, default=1000, help="N for motion_planning rows (collected)")
    ap.add_argument("--collect-batch", type=int, default=64, help="episodes per chain call when collecting")
    ap.add_argument("--collect-seconds", type=float, default=None, help="wall-time cap of a collection")
    ap.add_argument("--randomize", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--plan-reuse", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--pool-episodes", type=int, default=16)
    ap.add_argument("--modes", default="no_subgoal,subgoals,freeze_dofs,motion_planning")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--work", default="/tmp/dexforge_bench_policy")
    ap.add_argument("--out", default="bench_policy.json")
    a = ap.parse_args()

    import torch

    from dexforge.recipes.gendexhand import TaskRunner, TrainOptions
    from dexforge.tasks.pipeline import GenerateOptions, generate_tasks
    from dexforge.utils.io import atomic_write_json

    torch.set_num_threads(1)
    os.environ.setdefault("MINARI_DATASETS_PATH", str(Path(a.work) / "datasets"))
    rows = []
    for key in a.tasks.split(","):
        gen = Path(a.work) / key
        s = generate_tasks(GenerateOptions(out=gen, instruction=TASKS[key], render=False, resume=True))
        task_dir = gen / s.tasks[0].task_dir
        rand = _randomize(task_dir) if a.randomize else None
        for mode in a.modes.split(","):
            t0 = time.perf_counter()
            n_want = a.n_success_mp if mode == "motion_planning" else a.n_success
            row = {"task": key, "mode": mode, "timesteps_per_stage": a.timesteps, "num_envs": a.num_envs,
                   "randomization": rand, "n_asked": n_want}
            try:
                r = TaskRunner(task_dir, TrainOptions(mode=mode, timesteps=a.timesteps, num_envs=a.num_envs,
                                                      pool_episodes=a.pool_episodes, progress=False,
                                                      plan_reuse=a.plan_reuse))
                tr = r.train()
                row["train_seconds"] = round(time.perf_counter() - t0, 1)
                ev = r.evaluate(a.episodes)
                row.update(train_env_steps=tr["train_env_steps"], success_rate=ev["success_rate"],
                           eval_episodes=ev["episodes"], per_stage=ev["per_stage"])
                steps, n = tr["train_env_steps"], 0
                if ev["success_rate"] > 0 and mode == "motion_planning":
                    t1 = time.perf_counter()
                    ds_id = f"bench/{key.replace('_', '-')}-mp-v0"
                    _drop_dataset(ds_id)
                    col = r.collect(n_want, ds_id, batch=a.collect_batch, progress=True,
                                    max_seconds=a.collect_seconds)
                    n, steps = col["episodes"], steps + col["env_steps"]
                    row.update(collect_env_steps=col["env_steps"], episodes_tried=col["episodes_tried"],
                               collect_seconds=round(time.perf_counter() - t1, 1),
                               collect_rollout_seconds=col["rollout_seconds"], plans=col["plans"])
                elif ev["success_rate"] > 0:
                    res = r.chain(max(n_want * 2, a.num_envs))
                    n = int(round(res["success_rate"] * res["episodes"]))
                    steps += res["env_steps"]
                row.update(successes=n, reached_n=n >= n_want, env_steps_to_successes=steps)
            except Exception as exc:  # noqa: BLE001 - a benchmark row records failures
                row["error"] = f"{type(exc).__name__}: {exc}"[:400]
            row["seconds"] = round(time.perf_counter() - t0, 1)
            rows.append(row)
            print(json.dumps(row), flush=True)
            atomic_write_json(Path(a.out), {"rows": rows})  # after every row: a stopped bench keeps its rows


def _randomize(task_dir: Path) -> dict:
    """Give ``task.yaml`` the bench randomization when it has none; returns the randomization in use."""
    import yaml

    p = task_dir / "task.yaml"
    d = yaml.safe_load(p.read_text())
    cur = d.get("randomization") or {}
    if not any(float(v or 0.0) for v in cur.values()):
        d["randomization"] = {**cur, **BENCH_RANDOMIZATION}
        p.write_text(yaml.safe_dump(d, sort_keys=False))
    return d["randomization"]


def _drop_dataset(ds_id: str) -> None:
    import shutil

    from dexforge.learn.datasets import datasets_root

    if (datasets_root() / ds_id).exists():
        shutil.rmtree(datasets_root() / ds_id)


if __name__ == "__main__":
    main()
