"""CoDex Table 5 / Fig. 3 (right) analogue on the six tasks, with seconds per grasp and wall time per task.

    python bench/bench_codex.py --out runs/bench_codex [--rl-episodes 192] [--tasks spray_plant,grind_salt]

Per task: ``run_codex`` on the task's held-out phrasing (``codex_tasks.HELD_OUT``; 3 candidates x 5
randomized trials); the initial candidates (primitive alone: the average candidate and the oracle best), the PPO policy and
CoDex (the PPO policy validated per candidate, ``CodexConfig.validate``) on the same worlds. Writes
``<out>/bench_codex.json`` (one row per task, rewritten after each task: resumable with the run dirs).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def _load() -> list[float]:
    with open("/proc/loadavg") as f:
        return [float(v) for v in f.read().split()[:3]]


def main() -> None:
    from dexforge.recipes.codex import CodexConfig, run_codex
    from dexforge.recipes.codex_tasks import HELD_OUT, TASKS
    from dexforge.utils.io import atomic_write_json

    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="runs/bench_codex")
    ap.add_argument("--rl-episodes", type=int, default=512)
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--goal", default="vlm-cem")
    ap.add_argument("--json-out", default=None, help="also write the rows here, e.g. bench/codex_ppo512.json")
    args = ap.parse_args()
    out = Path(args.out)
    phrasing = {task: text for text, task in HELD_OUT.items()}
    rows = []
    for name in args.tasks.split(","):
        t = TASKS[name]
        t0, c0 = time.perf_counter(), time.process_time()
        m = run_codex(phrasing[name], out / name, cfg=CodexConfig(rl_episodes=args.rl_episodes, goal=args.goal,
                                                                   video=False))
        ok = [g for g in m["grasps"] if g["feasible"]]
        row = {"task": name, "instruction": phrasing[name], "tool": t.tool, "initial_average": m["initial"]["average"],
               "initial_oracle": m["initial"]["oracle"], "initial_per_candidate": m["initial"]["per_candidate"],
               "codex": m.get("codex", {}).get("average"),
               "codex_per_candidate": m.get("codex", {}).get("per_candidate"),
               "ppo": m.get("ppo", {}).get("average"), "ppo_per_candidate": m.get("ppo", {}).get("per_candidate"),
               "validation": m.get("validation"),
               "codex_rates": {k: m[k] for k in ("stable", "moved", "actuated", "holistic")},
               "grounding": m["grounding"], "goal_score": m["goal_score"],
               "seconds_per_grasp": round(sum(g["seconds"] for g in m["grasps"]) / max(len(ok), 1), 2),
               "seconds": m["seconds"], "rl_seconds": m.get("rl", {}).get("seconds"),
               "wall_seconds": round(time.perf_counter() - t0, 1),
               "cpu_seconds": round(time.process_time() - c0, 1), "load": _load()}
        rows.append(row)
        print(json.dumps(row), flush=True)
        atomic_write_json(out / "bench_codex.json", {"rows": rows})
        if args.json_out:
            atomic_write_json(Path(args.json_out), {"rl_episodes": args.rl_episodes, "goal": args.goal,
                                                    "rows": rows})


if __name__ == "__main__":
    main()
