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
    train_steps: int = 20_000
    """PPO env steps of a stage trained from scratch (the first configuration of each scenario)."""
    reuse_steps: int = 4_000
    """PPO env steps of configurations 2..10, each starting from the previous configuration's policy for the
    same stage (policy reuse); 0 trains every configuration from scratch with ``train_steps``."""
    num_envs: int = 16
    """Training worlds."""
    eval_envs: int = 8
    """Evaluation worlds per configuration."""
    modes: tuple[str, ...] = ("keypoint", "pose")
    chain: bool = True
    scenarios: tuple[str, ...] = tuple(SCENARIOS)


def _cfg(cfg: BenchConfig, i: int, mode: str = "keypoint", stages: int = 1) -> IkerConfig:
    steps = cfg.train_steps if i == 0 or cfg.reuse_steps == 0 else cfg.reuse_steps
    return IkerConfig(mode=mode, num_envs=cfg.num_envs, train_steps=steps, eval_envs=cfg.eval_envs,
                      max_stages=stages)


def _scenario_row(name: str, mode: str, out: Path, client, cfg: BenchConfig, progress) -> dict[str, Any]:
    sc = SCENARIOS[name]
    t0, eps, zero, reuse = time.perf_counter(), [], [], {}
    for i in range(cfg.configs):
        scene = sc.config(i)
        m = run_iker(scene.instruction, scene, out / name / mode / f"config_{i}", client, _cfg(cfg, i, mode),
                     reuse=reuse if cfg.reuse_steps else None)
        eps += [e["success"] for e in m["episodes"]]
        zero += [s["zero_action_success_rate"] for s in m["stages"]]
        reuse = {s["stage"]: s["policy"] for s in m["stages"]}
        progress(f"[iker bench] {name} {mode} config {i + 1}/{cfg.configs}: success {m['success_rate']:.2f} "
                 f"({time.perf_counter() - t0:.0f} s)")
    return {"scenario": name, "mode": mode, "success_rate": round(sum(eps) / max(len(eps), 1), 3),
            "episodes": len(eps), "configs": cfg.configs,
            "zero_action_success_rate": round(sum(zero) / max(len(zero), 1), 3), "paper": sc.paper[mode],
            "train_steps": cfg.train_steps, "reuse_steps": cfg.reuse_steps,
            "wall_seconds_per_task": round((time.perf_counter() - t0) / cfg.configs, 1)}


def _chain_row(out: Path, client, cfg: BenchConfig, progress) -> dict[str, Any]:
    t0, per_step, reuse = time.perf_counter(), [0, 0, 0], {}
    for i in range(cfg.configs):
        scene = CHAIN.config(i)
        m = run_iker(scene.instruction, scene, out / "chain" / f"config_{i}", client, _cfg(cfg, i, stages=4),
                     reuse=reuse if cfg.reuse_steps else None)
        good = sum(1 for s in m["stages"] if s["success_world0"])  # stages that succeeded, retries included
        for j in range(min(good, 3)):
            per_step[j] += 1
        reuse.update({s["stage"]: s["policy"] for s in m["stages"]})
        progress(f"[iker bench] chain config {i + 1}/{cfg.configs}: {good} step(s) succeeded, done={m['done']} "
                 f"({time.perf_counter() - t0:.0f} s)")
    return {"scenario": "chain", "mode": "keypoint", "per_step": per_step, "configs": cfg.configs,
            "paper": [8, 5, 4], "train_steps": cfg.train_steps, "reuse_steps": cfg.reuse_steps,
            "wall_seconds_per_task": round((time.perf_counter() - t0) / cfg.configs, 1)}


def run_bench(out_dir, client, cfg: BenchConfig | None = None, *, progress=print) -> list[dict[str, Any]]:
    """Keypoint rows, the chain, then pose rows; each row is saved when done and skipped on a rerun."""
    cfg = cfg or BenchConfig()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "bench.json"
    rows: list[dict[str, Any]] = json.loads(path.read_text()) if path.is_file() else []
    jobs = [(n, "keypoint") for n in cfg.scenarios if "keypoint" in cfg.modes]
    jobs += [("chain", "keypoint")] if cfg.chain else []
    jobs += [(n, m) for m in cfg.modes if m != "keypoint" for n in cfg.scenarios]
    for name, mode in jobs:
        if any(r["scenario"] == name and r["mode"] == mode for r in rows):
            continue
        row = _chain_row(out, client, cfg, progress) if name == "chain" else _scenario_row(name, mode, out, client,
                                                                                            cfg, progress)
        rows.append(row)
        atomic_write_json(path, rows)
    return rows
