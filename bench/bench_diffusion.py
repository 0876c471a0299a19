"""Door goal-adaptation benchmark (DexHandDiff Table 2 layout) and control frequency on this CPU.

    python bench/bench_diffusion.py --run RUN [--seeds 5 --tries 1] [--methods ours,diffuser-guided,...]
        [--tasks door-open-30,...] [--out bench_diffusion.json]

RUN comes from `dexforge diffuse train`. Prints one JSON object with every (task, method) cell plus the
unseen-goal averages used by the bar (ours vs diffuser-guided on 30°, 50°, 70°, close)."""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

DOOR_TASKS = ["door-open-30", "door-open-50", "door-open-70", "door-open-90", "door-open-110", "door-close"]
UNSEEN = ["door-open-30", "door-open-50", "door-open-70", "door-close"]
METHODS = ["ours", "diffuser-inpaint", "diffuser-guided", "decision-diffuser", "diffusion-policy"]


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
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--tries", type=int, default=1)
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--tasks", default=",".join(DOOR_TASKS))
    ap.add_argument("--steps", type=int, default=8, help="DPM-Solver++ steps")
    ap.add_argument("--samples", type=int, default=4, help="candidates per plan for guided methods")
    ap.add_argument("--guide-scale", type=float, default=0.1, help="guidance step (PlanConfig.guide_scale)")
    ap.add_argument("--block-norm", action="store_true", help="per action/state block guidance step")
    ap.add_argument("--rollout-steps", type=int, default=0, help="ours: energy on a k-step dynamics rollout")
    ap.add_argument("--out", default="bench_diffusion.json")
    a = ap.parse_args()

    import torch

    from dexforge.diffusion.envs import get_task
    from dexforge.diffusion.evaluate import evaluate
    from dexforge.diffusion.planner import PlanConfig, Planner
    from dexforge.utils.io import atomic_write_json

    torch.set_num_threads(1)
    bundle = torch.load(os.path.join(a.run, "model.pt"), weights_only=False)
    res = {"cpu": cpu_name(), "cores": os.cpu_count(), "loadavg_start": os.getloadavg(), "seeds": a.seeds,
           "tries": a.tries, "scheduler": f"dpmsolver++/{a.steps}", "samples": a.samples,
           "guide_scale": a.guide_scale, "block_norm": a.block_norm, "rollout_steps": a.rollout_steps,
           "train_config": bundle["config"], "train_stats": bundle["stats"], "cells": []}
    t0 = time.time()
    for task in a.tasks.split(","):
        for method in a.methods.split(","):
            p = Planner(bundle, method, cfg=PlanConfig(steps=a.steps, samples=a.samples, guide_scale=a.guide_scale,
                                                       block_norm=a.block_norm, rollout_steps=a.rollout_steps))
            r = evaluate(p, get_task(task), seeds=a.seeds, tries=a.tries)
            r["params"] = p.params
            res["cells"].append(r)
            print(json.dumps({k: r[k] for k in ("task", "method", "success_rate", "ghost_l2", "control_hz")}), flush=True)
            res["wall_s"] = time.time() - t0
            atomic_write_json(a.out, res)
    avg = {}
    for m in a.methods.split(","):
        cells = [c for c in res["cells"] if c["method"] == m and c["task"] in UNSEEN]
        if cells:
            avg[m] = sum(c["success_rate"] for c in cells) / len(cells)
    res["unseen_avg_success"] = avg
    res["loadavg_end"] = os.getloadavg()
    allc = {}
    for m in a.methods.split(","):
        cells = [c for c in res["cells"] if c["method"] == m]
        if cells:
            allc[m] = sum(c["success_rate"] for c in cells) / len(cells)
    res["all_avg_success"] = allc
    ours_hz = [c["control_hz"] for c in res["cells"] if c["method"] == "ours"]
    res["ours_control_hz_min"] = min(ours_hz) if ours_hz else None
    if "ours" in avg and "diffuser-guided" in avg:
        res["bar_unseen_ours_beats_diffuser_guided"] = avg["ours"] > avg["diffuser-guided"]
    if ours_hz:
        res["bar_control_hz_ge_10"] = min(ours_hz) >= 10.0
    atomic_write_json(a.out, res)
    print(json.dumps({k: v for k, v in res.items() if k != "cells"}, indent=2))


if __name__ == "__main__":
    main()
