"""What PPO adds over the primitive priors: per RL stage and for the whole chain, on randomized worlds.

    python bench/bench_ppo.py --tasks pick_bottle --budgets 0,2000,8000,30000 --num-envs 32 --episodes 64

For each task (motion_planning mode, generated with the heuristic backend; a task without randomization gets
``bench_policy.BENCH_RANDOMIZATION``): the chain with every RL stage at action 0 (the prior alone), then per
PPO budget a fresh training (same seed) and the chain with the trained deterministic policies. Both chains run
from the same ``--episodes`` held-out resets. ``--set`` overrides options for every budget, e.g.
``--set residual_scale=0.02,0.3 --set ppo.normalize=false --set ppo.log_std_init=-2``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_policy import TASKS, _randomize  # noqa: E402


def _apply(opts, assignments: list[str]) -> dict:
    """``key=value`` overrides on TrainOptions (``ppo.<field>`` for PPOConfig); returns them as a dict."""
    out = {}
    for a in assignments:
        key, val = a.split("=", 1)
        target, name = (opts.ppo, key[4:]) if key.startswith("ppo.") else (opts, key)
        cur = getattr(target, name)
        if isinstance(cur, bool):
            v = val.lower() in ("1", "true", "yes")
        elif isinstance(cur, tuple):
            v = tuple(float(x) for x in val.split(","))
        elif isinstance(cur, list):
            v = [int(x) for x in val.split(",")]
        else:
            v = type(cur)(val)
        setattr(target, name, v)
        out[key] = v
    return out


def _rates(res: dict) -> dict:
    return {"success_rate": res["success_rate"], "episodes": res["episodes"],
            "per_stage": {p["stage"]: f"{p['succeeded']}/{p['entered']}" for p in res["per_stage"]}}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", default="pick_bottle")
    ap.add_argument("--budgets", default="0,2000,8000,30000")
    ap.add_argument("--num-envs", type=int, default=32)
    ap.add_argument("--episodes", type=int, default=64)
    ap.add_argument("--pool-episodes", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], help="TrainOptions override key=value (ppo.<field>)")
    ap.add_argument("--work", default="/tmp/dexforge_bench_ppo")
    ap.add_argument("--out", default="bench_ppo.json")
    a = ap.parse_args()

    import torch

    from dexforge.recipes.gendexhand import EVAL_RESET_OFFSET, TaskRunner, TrainOptions
    from dexforge.tasks.pipeline import GenerateOptions, generate_tasks

    torch.set_num_threads(1)
    rows = []
    for key in a.tasks.split(","):
        gen = Path(a.work) / key
        s = generate_tasks(GenerateOptions(out=gen, instruction=TASKS[key], render=False, resume=True))
        task_dir = gen / s.tasks[0].task_dir
        rand = _randomize(task_dir)
        base = None
        for budget in [int(b) for b in a.budgets.split(",")]:
            t0 = time.perf_counter()
            opts = TrainOptions(timesteps=budget, num_envs=a.num_envs, pool_episodes=a.pool_episodes,
                                progress=False, seed=a.seed)
            sets = _apply(opts, a.set)
            r = TaskRunner(task_dir, opts)
            tr = r.train()
            t_train = time.perf_counter() - t0
            if base is None:
                base = _rates(r.chain(a.episodes, zero_residual=True, reset_offset=EVAL_RESET_OFFSET))
                print(json.dumps({"task": key, "prior_alone": base}), flush=True)
            ev = _rates(r.chain(a.episodes, reset_offset=EVAL_RESET_OFFSET))
            train_rates = {st["stage"]: st.get("pool_success_rate") for st in tr["stages"]}
            row = {"task": key, "budget": budget, "num_envs": a.num_envs, "set": sets, "randomization": rand,
                   "prior_alone": base, "after_ppo": ev, "pool_rates_after_training": train_rates,
                   "train_env_steps": tr["train_env_steps"], "train_seconds": round(t_train, 1),
                   "seconds": round(time.perf_counter() - t0, 1)}
            rows.append(row)
            print(json.dumps(row), flush=True)
    Path(a.out).write_text(json.dumps({"rows": rows}, indent=2))


if __name__ == "__main__":
    main()
