"""Functional grasp synthesis: feasible grasps, seconds per grasp, activation accuracy, diversity, solvers.

Bars (issue 14): >= 8 of 10 feasible functional grasps on each functional object, median <= 0.5 s per
feasible grasp on this CPU (load stated), activation fingertip within 1 cm of the activation point.

Prints one JSON object (also written to ``--out``); progress lines go to stderr. Run:
``python bench/bench_grasp.py [--num 10] [--seed 0] [--solvers LD_SLSQP,LD_MMA,LN_COBYLA] [--out FILE]``.
``seconds`` is wall time per grasp including the failed attempts before it; ``cpu_seconds`` is this
process's CPU time over the same span (on a shared machine wall time mostly measures the other jobs).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import sys
import time

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


def _load() -> list[float]:
    with open("/proc/loadavg") as f:
        return [float(v) for v in f.read().split()[:3]]


def _pct(values, q) -> float | None:
    return round(float(np.percentile(values, q)), 4) if len(values) else None


def _rot_angle_deg(q1: np.ndarray, q2: np.ndarray) -> float:
    return float(np.degrees(2 * np.arccos(min(1.0, abs(float(q1 @ q2))))))


def diversity(grasps) -> dict:
    """Mean pairwise differences between grasps: joints (rad, L2 over 16), hand position (cm), hand
    orientation (deg); and how many distinct activation fingers were used."""
    pairs = list(itertools.combinations(grasps, 2))
    if not pairs:
        return {"pairs": 0}
    return {
        "pairs": len(pairs),
        "joints_l2_rad": round(float(np.mean([np.linalg.norm(a.q[7:] - b.q[7:]) for a, b in pairs])), 3),
        "position_cm": round(float(np.mean([100 * np.linalg.norm(a.q[:3] - b.q[:3]) for a, b in pairs])), 2),
        "orientation_deg": round(float(np.mean([_rot_angle_deg(a.q[3:7], b.q[3:7]) for a, b in pairs])), 1),
        "fingers": sorted({g.finger for g in grasps}),
    }


def run_object(object_id: str, num: int, seed: int, algorithm: str, table: bool = False) -> tuple[dict, list]:
    from dexforge.grasp import GraspConfig, synthesize

    t0 = time.perf_counter()
    grasps = synthesize(object_id, num=num, seed=seed, config=GraspConfig(algorithm=algorithm, table=table))
    wall = time.perf_counter() - t0
    ok = [g for g in grasps if g.feasible]
    row = {
        "object": object_id, "algorithm": algorithm, "table": table, "num": num, "feasible": len(ok),
        "seconds_median": _pct([g.seconds for g in ok], 50), "seconds_p90": _pct([g.seconds for g in ok], 90),
        "cpu_seconds_median": _pct([g.cpu_seconds for g in ok], 50),
        "cpu_seconds_p90": _pct([g.cpu_seconds for g in ok], 90),
        "attempts_mean": round(float(np.mean([g.attempts for g in grasps])), 2),
        "metric_median": _pct([g.metric for g in ok], 50), "metric_min": _pct([g.metric for g in ok], 0),
        "ferrari_canny_median": _pct([g.ferrari_canny for g in ok], 50),
        "activation_distance_mm_median": _pct([1000 * g.activation_distance for g in ok], 50),
        "activation_distance_mm_max": _pct([1000 * g.activation_distance for g in ok], 100),
        "activation_angle_deg_median": _pct([g.activation_angle for g in ok], 50),
        "activation_angle_deg_max": _pct([g.activation_angle for g in ok], 100),
        "max_penetration_mm": _pct([1000 * g.max_penetration for g in ok], 100),
        "diversity": diversity(ok),
        "wall_s": round(wall, 2),
    }
    row["pass"] = bool(len(ok) >= 0.8 * num and row["seconds_median"] is not None and row["seconds_median"] <= 0.5
                       and row["activation_distance_mm_max"] <= 10.0)
    return row, grasps


def main() -> None:
    from dexforge.assets.objects.functional import FUNCTIONAL_IDS

    ap = argparse.ArgumentParser()
    ap.add_argument("--objects", default=",".join(FUNCTIONAL_IDS), help="comma-separated object ids")
    ap.add_argument("--num", type=int, default=10, help="grasps per object")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--algorithm", default="LD_SLSQP", help="solver of the main table")
    ap.add_argument("--solvers", default="LD_SLSQP,LD_MMA,LN_COBYLA", help="solver comparison ('' to skip)")
    ap.add_argument("--solver-objects", default="functional/spray_bottle,functional/flashlight")
    ap.add_argument("--solver-num", type=int, default=5)
    ap.add_argument("--table", action="store_true", help="main table with the support plane z = 0 as an obstacle")
    ap.add_argument("--renders", default=None, help="directory for one PNG per grasp of the main table")
    ap.add_argument("--out", default=None, help="also write the JSON here (atomic)")
    args = ap.parse_args()

    load_start = _load()
    rows, solver_rows = [], []
    for oid in [o for o in args.objects.split(",") if o]:
        row, grasps = run_object(oid, args.num, args.seed, args.algorithm, args.table)
        row["load"] = _load()
        rows.append(row)
        print(f"[grasp] {oid}: {row['feasible']}/{args.num} feasible, median {row['seconds_median']} s "
              f"(cpu {row['cpu_seconds_median']} s), load {row['load'][0]}", file=sys.stderr, flush=True)
        if args.renders:
            from dexforge.grasp.render import render_grasps

            render_grasps(grasps, os.path.join(args.renders, oid.replace("/", "_")))
    for alg in [a for a in args.solvers.split(",") if a]:
        for oid in [o for o in args.solver_objects.split(",") if o]:
            row, _ = run_object(oid, args.solver_num, args.seed + 100, alg)
            row["load"] = _load()
            solver_rows.append({k: row[k] for k in ("object", "algorithm", "num", "feasible", "seconds_median",
                                                    "cpu_seconds_median", "metric_median", "attempts_mean",
                                                    "load")})
            print(f"[grasp] solver {alg} {oid}: {row['feasible']}/{args.solver_num}, median {row['seconds_median']} s",
                  file=sys.stderr, flush=True)
    out = {
        "bench": "grasp",
        "machine": f"{platform.machine()} {os.cpu_count()} cores",
        "load_start": load_start, "load_end": _load(),
        "bars": {"feasible_of_10": 8, "seconds_median": 0.5, "activation_distance_mm": 10.0},
        "rows": rows, "solvers": solver_rows,
        "pass": all(r["pass"] for r in rows),
    }
    text = json.dumps(out, indent=1)
    if args.out:
        from dexforge.utils.io import atomic_write_text

        atomic_write_text(args.out, text + "\n")
    print(text)


if __name__ == "__main__":
    main()
