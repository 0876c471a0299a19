"""PPO benchmarks.

    python bench/bench_ppo.py [--quick] [--out bench_ppo.json]      # = dexforge bench ppo (dexforge.learn.bench)
    python bench/bench_ppo.py --prior-ablation --task pick_bottle --stage 1 --budgets 0,2000,8000,30000

The first form writes the throughput and from-scratch rows (see :mod:`dexforge.learn.bench`).

``--prior-ablation``: what PPO adds over the primitive priors, per RL stage, on randomized worlds.

For one task (motion_planning mode, generated with the heuristic backend; a task without randomization gets
``bench_policy.BENCH_RANDOMIZATION``) and one RL stage k: the stages before k run with their priors alone
(MP plans, RL stages at action 0) from ``--pool`` training resets and ``--episodes`` held-out resets; their
successful end states are stage k's training pool and evaluation pool. Stage k is then rolled out on the
evaluation pool with action 0 (the prior alone) and, per PPO budget, after a fresh PPO run (same seed) on the
training pool with the trained deterministic policy. ``--set`` overrides options (one config per ``--set``
group, ``;``-separated), e.g. ``--set "ppo.normalize=false;residual_scale=0.02,0.3"``. JSON lines on stdout.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_policy import TASKS, _randomize  # noqa: E402


def _apply(opts, assignments: list[str]) -> dict:
    """``key=value`` overrides on TrainOptions (``ppo.<field>`` for PPOConfig); returns them as a dict."""
    out = {}
    for a in [x for x in assignments if x.strip()]:
        key, val = a.strip().split("=", 1)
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


def _advance(runner, j: int, pool: np.ndarray) -> np.ndarray:
    """Successful end states of stage ``j`` run with its prior alone (MP plan / action 0) from ``pool``."""
    from dexforge.learn.eval import rollout_stage, zero_policy

    env = runner.stage_env(j, pool)
    if runner.stages[j].method == "RL":
        ro = rollout_stage(env, pool, policy=zero_policy(env.action_dim))
    else:
        ro = rollout_stage(env, pool, plan_target=runner.plan_for(j), plan_library=runner.plan_library(j))
    out = ro.end_states[ro.success]
    if len(out) == 0:
        raise SystemExit(f"stage {j} ({runner.stages[j].name}) never succeeded from its prior")
    return out


def _failures(env, ro) -> dict:
    """Why the failed rows failed, from the stage's end states: finger groups touching, thumb, object moved."""
    sim = env.sim
    fails = np.flatnonzero(~ro.success)
    if not len(fails):
        return {}
    obj = env.view.object_names[0] if env.view.object_names else None
    out: dict[str, float] = {}
    n = sim.num_envs
    touch, thumb, moved = [], [], []
    for s in range(0, len(fails), n):
        rows = fails[s:s + n]
        sim.set_state(ro.end_states[rows], np.arange(len(rows)))
        env.view.refresh()
        if obj is not None:
            cf = np.asarray(env.view.contact_forces(obj))[: len(rows)]  # [R, 6]
            touch += list((cf[:, :5] > 0.05).sum(-1))
            thumb += list(cf[:, 0] > 0.05)
    out["fingers_touching_mean"] = round(float(np.mean(touch)), 2) if touch else 0.0
    out["thumb_touching"] = round(float(np.mean(thumb)), 2) if thumb else 0.0
    out["lengths_mean"] = round(float(ro.lengths[fails].mean()), 1)
    del moved
    return out


def main() -> None:
    if "--prior-ablation" not in sys.argv:
        ap = argparse.ArgumentParser()
        ap.add_argument("--quick", action="store_true")
        ap.add_argument("--no-sb3", action="store_true")
        ap.add_argument("--work", default=None, help="keep checkpoints / TensorBoard here")
        ap.add_argument("--out", default="bench_ppo.json")
        a = ap.parse_args()
        from dexforge.learn.bench import PPOBenchConfig, run

        res = run(PPOBenchConfig(quick=a.quick, sb3=not a.no_sb3, work=a.work),
                  log=lambda row: print(json.dumps({k: v for k, v in row.items() if k != "curve"}), flush=True))
        Path(a.out).write_text(json.dumps(res, indent=2))
        return
    sys.argv.remove("--prior-ablation")
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="pick_bottle")
    ap.add_argument("--stage", type=int, default=1, help="index of the RL stage to measure")
    ap.add_argument("--budgets", default="0,2000,8000,30000")
    ap.add_argument("--num-envs", type=int, default=32)
    ap.add_argument("--pool", type=int, default=64, help="training resets (stage k's training pool)")
    ap.add_argument("--episodes", type=int, default=64, help="held-out resets (stage k's evaluation pool)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[""], help="';'-separated key=value overrides, one config each")
    ap.add_argument("--work", default="/tmp/dexforge_bench_ppo")
    ap.add_argument("--out", default="bench_ppo.json")
    a = ap.parse_args()

    import torch

    from dexforge.learn.eval import rollout_stage, zero_policy
    from dexforge.learn.train import StagePolicy, train_stage
    from dexforge.recipes.gendexhand import EVAL_RESET_OFFSET, TaskRunner, TrainOptions
    from dexforge.tasks.pipeline import GenerateOptions, generate_tasks

    torch.set_num_threads(1)
    gen = Path(a.work) / a.task
    s = generate_tasks(GenerateOptions(out=gen, instruction=TASKS[a.task], render=False, resume=True))
    task_dir = gen / s.tasks[0].task_dir
    rand = _randomize(task_dir)
    t0 = time.perf_counter()
    runner = TaskRunner(task_dir, TrainOptions(timesteps=0, num_envs=a.num_envs, pool_episodes=a.num_envs,
                                               progress=False, seed=a.seed))
    k = a.stage
    train_pool = runner._reset_pool(a.pool)
    for j in range(k + 1):  # generated code of stages 0..k (validated on their real start states)
        runner.generate_code(j, None if j == 0 else train_pool)
        if j < k:
            train_pool = _advance(runner, j, train_pool)
    eval_pool = runner._reset_pool(a.episodes, offset=EVAL_RESET_OFFSET)
    for j in range(k):
        eval_pool = _advance(runner, j, eval_pool)
    rs = runner.stages[k]
    if rs.method != "RL":
        raise SystemExit(f"stage {k} ({rs.name}) is a motion-planning stage")
    env = runner.stage_env(k, eval_pool)
    base = rollout_stage(env, eval_pool, policy=zero_policy(env.action_dim))
    head = {"task": a.task, "stage": rs.name, "control_mode": rs.control_mode, "randomization": rand,
            "train_pool": len(train_pool), "eval_pool": len(eval_pool),
            "prior_alone": f"{int(base.success.sum())}/{len(eval_pool)}", "prior_failures": _failures(env, base),
            "prior_success_steps": round(float(base.lengths[base.success].mean()), 1) if base.success.any() else None,
            "pools_seconds": round(time.perf_counter() - t0, 1)}
    print(json.dumps(head), flush=True)
    rows = []
    for group in a.set:
        for budget in [int(b) for b in a.budgets.split(",")]:
            t1 = time.perf_counter()
            opts = TrainOptions(timesteps=budget, num_envs=a.num_envs, progress=False, seed=a.seed)
            sets = _apply(opts, group.split(";"))
            runner.opts = opts
            sdir = Path(a.work) / "runs" / f"{a.task}_{k}_{abs(hash(group)) % 10**6}_{budget}"
            res = train_stage(runner.stage_env(k, train_pool), sdir, timesteps=budget, cfg=opts.ppo,
                              seed=a.seed + k, progress=False)
            t_train = time.perf_counter() - t1
            env = runner.stage_env(k, eval_pool)
            ro = rollout_stage(env, eval_pool, policy=StagePolicy(sdir))
            hist = res.history
            row = {**{key: head[key] for key in ("task", "stage", "prior_alone")}, "budget": budget, "set": sets,
                   "after_ppo": f"{int(ro.success.sum())}/{len(eval_pool)}", "failures": _failures(env, ro),
                   "success_steps": round(float(ro.lengths[ro.success].mean()), 1) if ro.success.any() else None,
                   "train_success_first_last": [h.get("rollout/success_rate") for h in (hist[:1] + hist[-1:])]
                   if hist else None,
                   "train_seconds": round(t_train, 1), "seconds": round(time.perf_counter() - t1, 1)}
            rows.append(row)
            print(json.dumps(row), flush=True)
    Path(a.out).write_text(json.dumps({"head": head, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
