"""CoDex Table 5 / Fig. 3 (right) analogue on the six tasks, with seconds per grasp and wall time per task.

    python bench/bench_codex.py --out runs/bench_codex [--rl-episodes 192] [--tasks spray_plant,grind_salt]

Per task: ``run_codex`` (3 candidates x 5 randomized trials); the initial candidates (primitive alone: the
average candidate and the oracle best) and CoDex after PPO on the same worlds. Writes
``<out>/bench_codex.json`` (one row per task, rewritten after each task: resumable with the run dirs).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def main() -> None:
    from dexforge.recipes.codex import CodexConfig, run_codex
    from dexforge.recipes.codex_tasks import TASKS
    from dexforge.utils.io import atomic_write_json

    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="runs/bench_codex")
    ap.add_argument("--rl-episodes", type=int, default=512)
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--goal", default="vlm-cem")
    args = ap.parse_args()
    out = Path(args.out)
    rows = []
    for name in args.tasks.split(","):
        t = TASKS[name]
        t0 = time.perf_counter()
        m = run_codex(t.instruction, out / name, cfg=CodexConfig(rl_episodes=args.rl_episodes, goal=args.goal,
                                                                  video=False))
        ok = [g for g in m["grasps"] if g["feasible"]]
        row = {"task": name, "tool": t.tool, "initial_average": m["initial"]["average"],
               "initial_oracle": m["initial"]["oracle"], "codex": m.get("codex", {}).get("average"),
               "codex_rates": {k: m[k] for k in ("stable", "moved", "actuated", "holistic")},
               "grounding": m["grounding"], "goal_score": m["goal_score"],
               "seconds_per_grasp": round(sum(g["seconds"] for g in m["grasps"]) / max(len(ok), 1), 2),
               "wall_seconds": round(time.perf_counter() - t0, 1)}
        rows.append(row)
        print(json.dumps(row), flush=True)
        atomic_write_json(out / "bench_codex.json", {"rows": rows})


if __name__ == "__main__":
    main()
