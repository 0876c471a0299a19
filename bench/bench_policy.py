"""Policy-generation benchmark (GenDexHand Figure 4 on this CPU): the three reference tasks under the four
modes with a fixed PPO budget per RL stage; success rate and env steps to reach N successes.

    python bench/bench_policy.py --timesteps 20000 --num-envs 32 --n-success 32 --out bench_policy.json

Tasks come from ``dexforge generate`` (heuristic backend) for each instruction. Env steps count training,
the start-pool rollouts of every stage and the chained collection rollouts.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

TASKS = {"open_cabinet": "open the cabinet door", "pick_bottle": "pick up the bottle",
         "apple_in_bowl": "put the apple in the bowl"}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--timesteps", type=int, default=20_000)
    ap.add_argument("--num-envs", type=int, default=32)
    ap.add_argument("--n-success", type=int, default=32)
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

    torch.set_num_threads(1)
    rows = []
    for key in a.tasks.split(","):
        gen = Path(a.work) / key
        s = generate_tasks(GenerateOptions(out=gen, instruction=TASKS[key], render=False, resume=True))
        task_dir = gen / s.tasks[0].task_dir
        for mode in a.modes.split(","):
            t0 = time.perf_counter()
            row = {"task": key, "mode": mode, "timesteps_per_stage": a.timesteps, "num_envs": a.num_envs}
            try:
                r = TaskRunner(task_dir, TrainOptions(mode=mode, timesteps=a.timesteps, num_envs=a.num_envs,
                                                      pool_episodes=a.pool_episodes, progress=False))
                tr = r.train()
                ev = r.evaluate(a.episodes)
                row.update(train_env_steps=tr["train_env_steps"], success_rate=ev["success_rate"],
                           per_stage=ev["per_stage"])
                steps, n = tr["train_env_steps"], 0
                if ev["success_rate"] > 0:
                    res = r.chain(max(a.n_success * 2, a.num_envs))
                    n = int(round(res["success_rate"] * res["episodes"]))
                    steps += res["env_steps"]
                row.update(successes=n, reached_n=n >= a.n_success, env_steps_to_successes=steps)
            except Exception as exc:  # noqa: BLE001 - a benchmark row records failures
                row["error"] = f"{type(exc).__name__}: {exc}"[:400]
            row["seconds"] = round(time.perf_counter() - t0, 1)
            rows.append(row)
            print(json.dumps(row))
    Path(a.out).write_text(json.dumps({"rows": rows}, indent=2))


if __name__ == "__main__":
    main()
