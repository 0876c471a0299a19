"""Door goal-adaptation benchmark (DexHandDiff Table 2 layout) on an existing run, and control frequency.

    python bench/bench_diffusion.py --run RUN [--seeds 10 --tries 1] [--methods ours,diffuser-guided,...]
        [--tasks door-open-30,...] [--plan '{"samples": 8}'] [--ours-plan '{"select_rollout": 8}']
        [--out bench_diffusion.json]

RUN comes from `dexforge diffuse train` (or the `run/` folder of `dexforge diffuse bench door`). Prints one
JSON line per (task, method) cell, then the summary: per method success per goal, ``unseen_avg`` (every
goal but 90°), ``avg`` over the six goals, ``control_hz``, ghost-state L2 and the quick-bench bars. The whole
demos -> train -> eval pipeline is `dexforge diffuse bench door [--quick]`; this script re-evaluates a run
with other sampler settings (the steps-vs-success curve, ablations)."""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

from dexforge.diffusion.door_bench import DOOR_TASKS, MODEL_OF, PAPER_TABLE2, bars, summarize


def cpu_name() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", required=True)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--tries", type=int, default=1)
    ap.add_argument("--seed0", type=int, default=1000, help="first env seed (seed i uses seed0 + 97 i)")
    ap.add_argument("--methods", default=",".join(MODEL_OF))
    ap.add_argument("--tasks", default=",".join(DOOR_TASKS))
    ap.add_argument("--plan", default="{}", help="PlanConfig overrides (JSON) for every method")
    ap.add_argument("--ours-plan", default="{}", help="extra PlanConfig overrides (JSON) for ours")
    ap.add_argument("--out", default="bench_diffusion.json")
    a = ap.parse_args()

    import torch

    from dexforge.diffusion.envs import get_task
    from dexforge.diffusion.evaluate import evaluate
    from dexforge.diffusion.planner import PlanConfig, Planner
    from dexforge.utils.io import atomic_write_json

    torch.set_num_threads(1)
    plan, ours_plan = json.loads(a.plan), json.loads(a.ours_plan)
    bundle = torch.load(os.path.join(a.run, "model.pt"), weights_only=False)
    methods, tasks = a.methods.split(","), a.tasks.split(",")
    res = {"cpu": cpu_name(), "cores": os.cpu_count(), "loadavg_start": os.getloadavg(), "seeds": a.seeds,
           "seed0": a.seed0,
           "tries": a.tries, "plan": plan, "ours_plan": ours_plan, "train_config": bundle["config"],
           "train_stats": bundle["stats"], "cells": []}
    t0 = time.time()
    for task in tasks:
        for method in methods:
            cfg = PlanConfig(**{**plan, **(ours_plan if method == "ours" else {})})
            p = Planner(bundle, method, cfg=cfg)
            r = evaluate(p, get_task(task), seeds=a.seeds, tries=a.tries, seed0=a.seed0, keep_episodes=True)
            r["params"], r["loadavg"] = p.params, os.getloadavg()
            res["cells"].append(r)
            print(json.dumps({k: r[k] for k in ("task", "method", "success_rate", "ghost_l2", "control_hz",
                                                "final_goal_values")}), flush=True)
            res["wall_s"] = time.time() - t0
            atomic_write_json(a.out, res)
    res.update(summarize(res["cells"], methods, tasks))
    res["bars"] = bars(res)
    res["paper_table2"] = {m: PAPER_TABLE2[m] for m in methods if m in PAPER_TABLE2}
    res["loadavg_end"] = os.getloadavg()
    atomic_write_json(a.out, res)
    print(json.dumps({k: v for k, v in res.items() if k not in ("cells", "train_config")}, indent=2))


if __name__ == "__main__":
    main()
