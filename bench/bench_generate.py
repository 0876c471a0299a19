"""Benchmark of generative simulation (issue 5): pass rates before/after refinement, diversity, speed.

    python bench/bench_generate.py --num 30 [--out DIR] [--no-render] [--perturb]

Prints one JSON object. Part A generates ``--num`` tasks with the offline backend (``dexforge generate``)
and reports the fraction passing every physical check before and after render-and-refine, the
diversity (mean pairwise cosine, all-MiniLM-L6-v2) and seconds per task. Part B (``--perturb``) plants
one random model-like defect per generated scene (wrong scale, sunk or floating, out of reach, behind
the robot, upside down, joint in the wrong state) and measures how often the loop repairs it.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def _perturb(cfg, rng: random.Random, req: dict[str, str]):
    from dexforge.assets.objects import OBJECTS

    objs = cfg.objects
    o = objs[rng.randrange(len(objs))]
    info = OBJECTS.get(o.asset).info
    kinds = ["scale_up", "scale_down", "sunk", "floating", "far", "behind"]
    if info.upright:
        kinds.append("upside_down")
    if o.name in req:
        kinds.append("joint")
    kind = rng.choice(kinds)
    new = cfg.model_copy(deep=True)
    t = new.object(o.name)
    x, y, z = t.pos
    if kind == "scale_up":
        t.scale = round(t.scale * rng.uniform(2.5, 5.0), 3)
    elif kind == "scale_down":
        t.scale = round(t.scale * rng.uniform(0.15, 0.4), 3)
    elif kind == "sunk":
        t.pos = (x, y, z - rng.uniform(0.01, 0.5 * info.size[2] + 0.01))
    elif kind == "floating":
        t.pos = (x, y, z + rng.uniform(0.05, 0.3))
    elif kind == "far":
        t.pos = (x + rng.uniform(0.6, 1.0), y, z)
    elif kind == "behind":
        t.pos = (-0.5 - rng.uniform(0.2, 0.4), y, z)
    elif kind == "upside_down":
        t.quat = (0.0, 1.0, 0.0, 0.0)
        t.pos = (x, y, z + info.size[2])
    else:
        from dexforge.tasks.directives import joint_target

        want = req[o.name]
        t.joint_state = {j.name: joint_target(j, "open" if want == "closed" else "close") for j in info.joints}
    return new, f"{kind}:{o.name}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--no-render", action="store_true")
    ap.add_argument("--perturb", action="store_true", help="also measure repair of planted defects")
    args = ap.parse_args(argv)

    from dexforge.fm import get_client
    from dexforge.tasks.checks import run_checks
    from dexforge.tasks.diversity import diversity_of_dir
    from dexforge.tasks.pipeline import GenerateOptions, generate_tasks, joint_requirements_for, load_task
    from dexforge.tasks.refine import refine_scene

    out = args.out or Path(tempfile.mkdtemp(prefix="bench_generate_")) / "run"
    t0 = time.perf_counter()
    summary = generate_tasks(GenerateOptions(out=out, num=args.num, seed=args.seed, render=not args.no_render))
    wall = time.perf_counter() - t0
    m = summary.metrics()
    div = diversity_of_dir(out).to_dict()
    result = {
        "num_tasks": m["num_tasks"],
        "backend": "heuristic",
        "frac_pass_before_refine": m["frac_pass_before_refine"],
        "frac_pass_after_refine": m["frac_pass_after_refine"],
        "mean_rounds": m["mean_rounds"],
        "seconds_per_task": round(wall / max(args.num, 1), 3),
        "diversity": div,
        "paper_mean_cosine": {"GenDexHand": 0.288, "RoboGen": 0.1906, "Meta-World": 0.5213},
        "families": sorted({json.loads((out / t.task_dir / "summary.json").read_text())["template"]
                            for t in summary.tasks if t.task_dir}),
        "render": not args.no_render,
        "out": str(out),
    }
    if args.perturb:
        rng = random.Random(args.seed)
        client = get_client("heuristic")
        rows, before, after = [], 0, 0
        tp = time.perf_counter()
        for t in summary.tasks:
            if not t.task_dir:
                continue
            cfg, prop = load_task(out / t.task_dir)
            req = joint_requirements_for(cfg, prop)
            bad, what = _perturb(cfg, rng, req)
            b = run_checks(bad, joint_requirements=req).passed
            res = refine_scene(client, bad, task_description=prop.description if prop else "", joint_requirements=req)
            before += b
            after += res.passed_after
            rows.append({"task": t.task_dir, "defect": what, "passed_before": b, "passed_after": res.passed_after,
                         "rounds": len(res.rounds)})
        n = max(len(rows), 1)
        result["perturbed"] = {"num": len(rows), "frac_pass_before_refine": round(before / n, 4),
                               "frac_pass_after_refine": round(after / n, 4),
                               "seconds_per_scene": round((time.perf_counter() - tp) / n, 3),
                               "failures": [r for r in rows if not r["passed_after"]]}
    sys.stdout.write(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
