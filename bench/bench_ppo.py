"""PPO benchmarks.

    python bench/bench_ppo.py [--quick] [--out bench_ppo.json]      # = dexforge bench ppo (dexforge.learn.bench)
    python bench/bench_ppo.py --prior-ablation --task pick_bottle --priors tuned,generic --budgets 30000

The first form writes the throughput and from-scratch rows (see :mod:`dexforge.learn.bench`).

``--prior-ablation``: what PPO adds over the primitive priors, per RL stage, on randomized worlds.

For one task (motion_planning mode, generated with the heuristic backend; a task without randomization gets
``bench_policy.BENCH_RANDOMIZATION``) and each RL stage k (``--stages``, default all): the stages before k run
with their **tuned** priors alone (MP plans, RL stages at action 0) from ``--pool`` training resets and
``--episodes`` held-out resets; their successful end states are stage k's training pool and evaluation pool,
the same for every prior. Per ``--priors`` entry (``tuned|generic|none``, ``TrainOptions.prior``) stage k is
rolled out on the evaluation pool with action 0 (the prior alone; not for ``none``) and, per PPO budget, after
a fresh PPO run (same seed) on the training pool, with the trained deterministic policy. ``--set`` overrides
options (one config per ``--set`` group, ``;``-separated), e.g. ``--set "ppo.normalize=false;residual_scale=
0.02,0.3"``. One JSON row per (stage, prior, set, budget) on stdout and in ``--out``: ``prior_alone`` and
``after_ppo`` (success rates on the same worlds), ``delta``, ``env_steps``, ``worlds``, ``load``, the mean
|action| of the trained policy (``residual_abs_mean``, in units of the residual scale) and why failures failed.
``--oracle [SCALES]`` adds, to generic rows, the success of the residual that turns the generic prior's targets
into the tuned prior's, clipped to the residual bound (the stage's, or each of ``"0.02,0.15;0.02,0.5"``): can
a residual of that size express the fix at all?
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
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
        if cur is None and "," in val:  # an optional tuple (e.g. residual_scale)
            v = tuple(float(x) for x in val.split(","))
        elif isinstance(cur, bool):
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


def _recording(policy, sink: list):
    """``policy`` that appends the mean |action| of every call to ``sink``."""
    def act(obs):
        out = policy(obs)
        sink.append(float(np.abs(np.clip(out, -1.0, 1.0)).mean()))
        return out
    return act


def _oracle(env, tuned, sink: list):
    """Policy for ``env`` (a generic-prior stage): the residual that turns its targets into the ``tuned``
    primitive's, ``(tuned - generic) / residual_scale`` clipped to [-1, 1]; appends max |tuned - generic| (rad)
    per call to ``sink``. Shows whether the bounded residual can express the tuned prior at all."""
    sim = env.sim
    free = sim.free_joint_ids
    arm = np.isin(free, np.asarray(sim.layout.groups.get("arm", []), dtype=np.int64))
    scale = np.where(arm, env.residual_scale[0], env.residual_scale[1])  # [A]
    own = env.prior.reset

    def reset(ids):
        own(ids)
        tuned.reset(ids)

    own_targets, cached = env.prior.targets, {}

    def targets():  # the step uses the generic targets this step's action was computed from (one clock tick)
        return cached.pop("g") if "g" in cached else own_targets()

    env.prior.reset, env.prior.targets = reset, targets
    tuned.reset(np.arange(env.num_envs))

    def act(obs):
        g = own_targets()  # [N, J]
        cached["g"] = g.copy()
        d = (tuned.targets() - g)[:, free]  # [N, A] rad
        sink.append(float(np.abs(d).max()))
        return np.clip(d / scale, -1.0, 1.0)
    return act


def _stage_rows(runner, k: int, prior: str, group: str, pools: tuple[np.ndarray, np.ndarray], a) -> list[dict]:
    """Prior alone and after PPO (per budget) of RL stage ``k`` with ``prior`` on the same evaluation pool."""
    from dataclasses import replace

    from dexforge.learn.eval import rollout_stage, zero_policy
    from dexforge.learn.train import StagePolicy, train_stage
    from dexforge.recipes.gendexhand import TrainOptions, mode_stages

    train_pool, eval_pool = pools
    opts = TrainOptions(timesteps=0, num_envs=a.num_envs, progress=False, seed=a.seed, prior=prior, log=False,
                        trial_run=not a.no_trial_run)
    sets = _apply(opts, group.split(";"))
    runner.opts = opts
    tuned_rs = runner.stages[k]
    if prior == "none":  # without a prior the stage keeps its decomposed control mode
        mode = mode_stages(runner.cfg, "motion_planning", runner.sim, prior="none")[k].control_mode
        runner.stages[k] = replace(tuned_rs, control_mode=mode)
    m, rows = len(eval_pool), []
    try:
        p_ok, p_fail = None, {}
        if prior != "none":
            env = runner.stage_env(k, eval_pool)
            base = rollout_stage(env, eval_pool, policy=zero_policy(env.action_dim))
            p_ok, p_fail = int(base.success.sum()), _failures(env, base)
        oracle = {}
        if a.oracle and prior == "generic":
            scales = [tuple(float(x) for x in g.split(",")) for g in a.oracle.split(";") if g.strip()]
            runner.opts = replace(opts, prior="tuned")
            tuned = runner.primitive_for(k)
            runner.opts = opts
            oracle["oracle"] = []
            for sc in scales or [runner.residual_scale(k)]:
                env, gap = runner.stage_env(k, eval_pool), []
                env.residual_scale = sc
                ro = rollout_stage(env, eval_pool, policy=_oracle(env, tuned, gap))
                oracle["oracle"].append({"residual_scale": list(sc), "success": round(float(ro.success.mean()), 4),
                                         "gap_max_rad": round(max(gap), 3) if gap else None})
        for budget in [int(b) for b in a.budgets.split(",")]:
            t1 = time.perf_counter()
            sdir = Path(a.work) / "runs" / f"{a.task}_{k}_{prior}_{a.set.index(group)}_{budget}"
            shutil.rmtree(sdir, ignore_errors=True)
            res = train_stage(runner.stage_env(k, train_pool), sdir, timesteps=budget, cfg=opts.ppo,
                              seed=a.seed + k, progress=False)
            t_train = time.perf_counter() - t1
            env, mags = runner.stage_env(k, eval_pool), []
            ro = rollout_stage(env, eval_pool, policy=_recording(StagePolicy(sdir), mags))
            ok, hist = int(ro.success.sum()), res.history
            row = {"task": a.task, "stage_index": k, "stage": runner.stages[k].name,
                   "control_mode": runner.stages[k].control_mode, "prior": prior, "set": sets,
                   "residual_scale": list(runner.residual_scale(k)), "worlds": m, "train_pool": len(train_pool),
                   "prior_alone": None if p_ok is None else round(p_ok / m, 4),
                   "prior_alone_count": None if p_ok is None else f"{p_ok}/{m}", "prior_failures": p_fail,
                   "after_ppo": round(ok / m, 4), "after_ppo_count": f"{ok}/{m}",
                   "delta": None if p_ok is None else round((ok - p_ok) / m, 4), **oracle,
                   "rolled_back_to": int(res.best["env_steps"]) if res.best and res.best["use_best"] else None,
                   "env_steps": res.timesteps, "failures": _failures(env, ro),
                   "residual_abs_mean": round(float(np.mean(mags)), 4) if mags else None,
                   "train_success_first_last": [h.get("rollout/success_rate") for h in (hist[:1] + hist[-1:])]
                   if hist else None,
                   "train_seconds": round(t_train, 1), "seconds": round(time.perf_counter() - t1, 1),
                   "load": [round(x, 2) for x in os.getloadavg()]}
            rows.append(row)
            print(json.dumps(row), flush=True)
    finally:
        runner.stages[k] = tuned_rs
    return rows


def prior_ablation(argv: list[str]) -> dict:
    """``--prior-ablation``: rows of prior alone vs after PPO per RL stage and prior (module docstring)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="pick_bottle")
    ap.add_argument("--task-dir", default=None, help="an existing task directory instead of generating --task")
    ap.add_argument("--no-trial-run", action="store_true", help="skip the sandbox trial run of generated code")
    ap.add_argument("--stages", default="all", help="indices of the RL stages to measure (comma list) or all")
    ap.add_argument("--priors", default="tuned,generic", help="comma list of tuned|generic|none")
    ap.add_argument("--budgets", default="30000", help="PPO env steps per run (comma list)")
    ap.add_argument("--num-envs", type=int, default=32)
    ap.add_argument("--pool", type=int, default=64, help="training resets (stage k's training pool)")
    ap.add_argument("--episodes", type=int, default=64, help="held-out resets (stage k's evaluation pool)")
    ap.add_argument("--stage-steps", type=int, default=None, help="control steps per stage episode (smoke tests)")
    ap.add_argument("--oracle", nargs="?", const=" ", default="",
                    help="generic rows: also the success of the residual that reproduces the tuned prior, at the "
                    "stage's residual scale or at each ';'-separated 'arm,other' scale given")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=None,
                    help="';'-separated key=value overrides, one config each (default: one config, no overrides)")
    ap.add_argument("--work", default="/tmp/dexforge_bench_ppo")
    ap.add_argument("--out", default="prior_ablation.json")
    a = ap.parse_args(argv)
    a.set = a.set or [""]

    import torch

    from dexforge.actions.stage import check_prior
    from dexforge.recipes.gendexhand import EVAL_RESET_OFFSET, TaskRunner, TrainOptions
    from dexforge.tasks.pipeline import GenerateOptions, generate_tasks

    torch.set_num_threads(1)
    priors = [check_prior(p) for p in a.priors.split(",")]
    if a.task_dir:
        task_dir = Path(a.task_dir)
        a.task = task_dir.name
    else:
        gen = Path(a.work) / a.task
        s = generate_tasks(GenerateOptions(out=gen, instruction=TASKS[a.task], render=False, resume=True))
        task_dir = gen / s.tasks[0].task_dir
    rand = _randomize(task_dir)
    t0 = time.perf_counter()
    extra = {} if a.stage_steps is None else {"stage_steps": a.stage_steps}
    base = TrainOptions(timesteps=0, num_envs=a.num_envs, pool_episodes=a.num_envs, progress=False, seed=a.seed,
                        log=False, trial_run=not a.no_trial_run, **extra)
    runner = TaskRunner(task_dir, base)
    rl = [k for k, rs in enumerate(runner.stages) if rs.method == "RL"]
    want = rl if a.stages == "all" else [int(x) for x in a.stages.split(",")]
    if not want or not set(want) <= set(rl):
        raise SystemExit(f"RL stages of {a.task}: {rl} (asked {want})")
    train_pool = runner._reset_pool(a.pool)
    eval_pool = runner._reset_pool(a.episodes, offset=EVAL_RESET_OFFSET)
    head = {"task": a.task, "mode": "motion_planning", "randomization": rand, "num_envs": a.num_envs,
            "stages": [f"{rs.name} ({rs.method}, {rs.control_mode})" for rs in runner.stages]}
    rows = []
    for k in range(max(want) + 1):
        runner.opts = base
        runner.generate_code(k, None if k == 0 else train_pool)
        if k in want:
            for prior in priors:
                for group in a.set:
                    rows += _stage_rows(runner, k, prior, group, (train_pool, eval_pool), a)
        if k < max(want):  # the next stage's pools: this stage's successes with its tuned prior alone
            runner.opts = base
            train_pool, eval_pool = _advance(runner, k, train_pool), _advance(runner, k, eval_pool)
    out = {"head": {**head, "seconds": round(time.perf_counter() - t0, 1)}, "rows": rows}
    Path(a.out).write_text(json.dumps(out, indent=2))
    return out


def main() -> None:
    if "--prior-ablation" in sys.argv:
        prior_ablation([x for x in sys.argv[1:] if x != "--prior-ablation"])
        return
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


if __name__ == "__main__":
    main()
