"""``dexforge iker bench``: IKER Table I's simulation columns (4 scenarios x {keypoint, pose}) and the chain.

Each row trains one policy per configuration (PPO from scratch, ``train_steps`` env steps) and scores the
held-out randomized evaluation worlds at 5 cm mean keypoint distance; ``success_rate`` averages over the
configurations' worlds. The chain row counts, per configuration, whether stage 1, 2, 3 succeeded in the
executed world (world 0). Rows are written to ``out/bench.json`` as they finish (a rerun skips finished
rows: resumable).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dexforge.recipes.iker import IkerConfig, run_iker
from dexforge.recipes.iker_scenarios import CHAIN, SCENARIOS
from dexforge.utils.io import atomic_write_json


@dataclass
class BenchConfig:
    """Budget of one bench run."""

    configs: int = 10
    """Configurations per scenario (the paper: 10)."""
    train_steps: int = 2048
    """PPO env steps per stage (default bench: the CPU budget; ``--full``: 20 000)."""
    num_envs: int = 16
    """Training worlds."""
    eval_envs: int = 8
    """Evaluation worlds per configuration."""
    modes: tuple[str, ...] = ("keypoint", "pose")
    chain: bool = True
    scenarios: tuple[str, ...] = tuple(SCENARIOS)


def run_bench(out_dir, client, cfg: BenchConfig | None = None, *, progress=print) -> list[dict[str, Any]]:
    cfg = cfg or BenchConfig()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "bench.json"
    rows: list[dict[str, Any]] = json.loads(path.read_text()) if path.is_file() else []
    have = {(r["scenario"], r.get("mode")) for r in rows}
    for name in cfg.scenarios:
        sc = SCENARIOS[name]
        for mode in cfg.modes:
            if (name, mode) in have:
                continue
            t0, eps, zero = time.perf_counter(), [], []
            for i in range(cfg.configs):
                scene = sc.config(i)
                m = run_iker(scene.instruction, scene, out / name / mode / f"config_{i}", client,
                             IkerConfig(mode=mode, num_envs=cfg.num_envs, train_steps=cfg.train_steps,
                                        eval_envs=cfg.eval_envs, max_stages=1))
                eps += [e["success"] for e in m["episodes"]]
                zero += [s["zero_action_success_rate"] for s in m["stages"]]
                progress(f"[iker bench] {name} {mode} config {i + 1}/{cfg.configs}: success {m['success_rate']:.2f}")
            row = {"scenario": name, "mode": mode, "success_rate": sum(eps) / max(len(eps), 1), "episodes": len(eps),
                   "configs": cfg.configs, "zero_action_success_rate": sum(zero) / max(len(zero), 1),
                   "paper": sc.paper[mode], "train_steps": cfg.train_steps,
                   "wall_seconds_per_task": round((time.perf_counter() - t0) / cfg.configs, 1)}
            rows.append(row)
            atomic_write_json(path, rows)
    if cfg.chain and ("chain", None) not in have:
        t0, per_step = time.perf_counter(), [0, 0, 0]
        for i in range(cfg.configs):
            scene = CHAIN.config(i)
            m = run_iker(scene.instruction, scene, out / "chain" / f"config_{i}", client,
                         IkerConfig(num_envs=cfg.num_envs, train_steps=cfg.train_steps, eval_envs=cfg.eval_envs,
                                    max_stages=4))
            ok = [s["success_world0"] for s in m["stages"]]
            good = 0
            for s in ok:  # a step counts once its stage succeeded (retries included), in order
                if s:
                    good += 1
            for j in range(min(good, 3)):
                per_step[j] += 1
            progress(f"[iker bench] chain config {i + 1}/{cfg.configs}: steps succeeded {good}")
        rows.append({"scenario": "chain", "mode": None, "per_step": per_step, "configs": cfg.configs,
                     "paper": [8, 5, 4], "wall_seconds_per_task": round((time.perf_counter() - t0) / cfg.configs, 1)})
        atomic_write_json(path, rows)
    return rows
