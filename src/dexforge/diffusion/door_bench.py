"""Door goal-adaptation benchmark (DexHandDiff Table 2): demos -> train -> evaluate every method on the six
door goals. Resumable: each stage's output is reused when present (``demos/demos.npz``, ``run/model.pt``
with the needed models, finished cells in ``bench.json``).

``quick``: ours and Diffuser-guided, 10 seeds x 1 try, sized to finish within 25 minutes on the 2-core CPU.
``paper``: all five methods, 10 seeds x 3 tries (the paper's protocol).
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

DOOR_TASKS = ("door-open-30", "door-open-50", "door-open-70", "door-open-90", "door-open-110", "door-close")
"""The six door goals (the paper's Table 2 columns)."""
TRAIN_TASK = "door-open-90"
"""The goal the demonstrations are for; every other goal counts as unseen."""
MODEL_OF = {"ours": "joint", "diffuser-inpaint": "state", "diffuser-guided": "state",
            "decision-diffuser": "state", "diffusion-policy": "action"}
"""Which trained diffusion model each method samples."""
PAPER_TABLE2 = {  # success % per goal (30, 50, 70, 90, 110, close) and average, 10 seeds x 3 tries
    "diffuser-inpaint": (16.7, 16.7, 6.7, 56.7, 10.0, 0.0, 17.8),
    "diffuser-guided": (10.0, 26.7, 10.0, 63.3, 6.7, 60.0, 29.5),
    "decision-diffuser": (0.0, 3.3, 16.7, 100.0, 30.0, 0.0, 25.0),
    "diffusion-policy": (16.7, 3.3, 13.3, 100.0, 3.3, 0.0, 22.8),
    "ours": (70.0, 56.7, 53.3, 90.0, 26.7, 58.3, 59.2),
}
"""DexHandDiff paper, Table 2."""
PAPER_TABLE2_STD = {  # ± over the 3 tries, per goal (30, 50, 70, 90, 110, close); 0 where the paper prints none
    "diffuser-inpaint": (4.7, 12.5, 4.7, 9.4, 8.2, 0.0),
    "diffuser-guided": (8.2, 17.0, 4.7, 18.7, 9.4, 8.2),
    "decision-diffuser": (0.0, 4.7, 4.7, 0.0, 8.2, 0.0),
    "diffusion-policy": (4.7, 4.7, 12.5, 0.0, 4.7, 0.0),
    "ours": (8.2, 4.7, 8.2, 8.2, 14.1, 13.4),
}
"""DexHandDiff paper, Table 2: the ± of each cell."""


@dataclass
class DoorBenchConfig:
    """What one benchmark run does."""

    episodes: int = 300
    """Scripted demonstrator attempts (``diffuse demos --episodes``)."""
    variety: bool = True
    """Perturbed demonstrations kept with labels (``data.DoorVariety``); False: 90° reach-and-hold only."""
    demo_seed: int = 0
    """Seed of the demonstrator."""
    dyn_noise_episodes: int = 60
    """Extra attempts with action noise whose transitions train only the dynamics models (0: none)."""
    steps: int = 3000
    """Gradient steps per diffusion model (upper bound)."""
    dyn_steps: int = 1500
    """Gradient steps of the dynamics and inverse-dynamics models."""
    max_minutes: float = 11.0
    """Wall-clock cap for the diffusion models together (the reached step count is in the result)."""
    dim: int = 32
    """U-Net base width (joint net: 32: 208 k parameters; 128: 3.08 M; 144: 3.89 M, the paper's size is 3.96 M)."""
    methods: tuple[str, ...] = ("ours", "diffuser-guided")
    """Methods to evaluate."""
    tasks: tuple[str, ...] = DOOR_TASKS
    """Goals to evaluate."""
    seeds: int = 10
    """Evaluation seeds per goal."""
    tries: int = 1
    """Tries per seed."""
    episode_steps: int = 0
    """Episode length override (0: the tasks' 200 steps; only for smoke tests)."""
    horizon: int = 16
    """Planning horizon H of the trained models."""
    train: dict = field(default_factory=dict)
    """Overrides of :class:`train.TrainConfig` (e.g. ``{"joint_goal_cond": True}``); part of the training key."""
    plan: dict = field(default_factory=dict)
    """Overrides of :class:`planner.PlanConfig` for every method (e.g. ``{"steps": 8}``)."""
    ours_plan: dict = field(default_factory=dict)
    """Extra overrides for ``ours`` only."""


QUICK = DoorBenchConfig(train={"joint_goal_cond": True}, plan={"replan": 4},
                        ours_plan={"samples": 8, "select_rollout": 8, "cfg_weight": 3.0})
"""``dexforge diffuse bench door --quick``: every method replans every 4 executed steps; ours samples the
goal-conditioned joint model with CFG ω = 3 on (goal − hinge) plus the contact guidance, draws 8 candidates
and keeps the one whose 8 first actions the learned dynamics predicts to score lowest (docs/diffusion.md)."""
PAPER = replace(QUICK, methods=tuple(MODEL_OF), tries=3)
"""``dexforge diffuse bench door`` (the paper's protocol: every method, 10 seeds x 3 tries). Trains exactly as
QUICK (3000 steps: 6000 measured no better, docs/diffusion.md), so both tables evaluate the same models and a
paper run in a quick run's directory reuses its demos and joint/state models, training only the action model."""


def summarize(cells: list[dict], methods, tasks) -> dict:
    """Per method: success per goal, ``unseen_avg`` (every goal but 90°), ``avg`` (all six), ``control_hz``."""
    out: dict = {"success_rate": {}, "success_std": {}, "unseen_avg": {}, "avg": {}, "control_hz": {}, "ghost_l2": {}}
    for m in methods:
        mc = {c["task"]: c for c in cells if c["method"] == m}
        if not mc:
            continue
        out["success_rate"][m] = {t: mc[t]["success_rate"] for t in tasks if t in mc}
        out["success_std"][m] = {t: mc[t]["success_std_over_tries"] for t in tasks if t in mc}
        unseen = [mc[t]["success_rate"] for t in tasks if t in mc and t != TRAIN_TASK]
        out["unseen_avg"][m] = float(np.mean(unseen)) if unseen else None
        out["avg"][m] = float(np.mean([mc[t]["success_rate"] for t in tasks if t in mc]))
        steps = sum(mc[t]["steps"] for t in mc)
        out["control_hz"][m] = steps / sum(mc[t]["wall_s"] for t in mc)
        gh = [mc[t]["ghost_l2"] for t in mc if mc[t]["ghost_l2"] is not None]
        out["ghost_l2"][m] = float(np.mean(gh)) if gh else None
    return out


def bars(summary: dict) -> dict:
    """The issue's bars on a quick run: ours unseen_avg >= 0.30, >= 0.15 above Diffuser-guided, >= 10 Hz."""
    u, hz = summary["unseen_avg"], summary["control_hz"]
    if "ours" not in u or "diffuser-guided" not in u:
        return {}
    return {"ours_unseen_ge_0.30": u["ours"] >= 0.30,
            "margin_ge_0.15": u["ours"] - u["diffuser-guided"] >= 0.15,
            "ours_hz_ge_10": hz["ours"] >= 10.0}


def _stage_key(d: Path) -> dict | None:
    import json

    p = d / "stage.json"
    return json.loads(p.read_text()) if p.exists() else None


def run_door_bench(cfg: DoorBenchConfig, out: str | Path, log=print) -> dict:
    """Run (or resume) the benchmark under ``out``; returns the JSON record (also ``out/bench.json``)."""
    import torch

    from dexforge.diffusion.data import TrajectoryDataset, collect_door_noise_transitions
    from dexforge.diffusion.demos import collect_demos
    from dexforge.diffusion.envs import get_task
    from dexforge.diffusion.evaluate import evaluate
    from dexforge.diffusion.planner import PlanConfig, Planner
    from dexforge.diffusion.train import TrainConfig, train_all
    from dexforge.utils.io import atomic_write_json

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    rec_path = out / "bench.json"
    rec: dict = {"config": asdict(cfg), "loadavg_start": list(os.getloadavg()), "cells": [], "stages_s": {}}
    if rec_path.exists():
        import json

        old = json.loads(rec_path.read_text())
        if old.get("config") == rec["config"]:
            rec["cells"], rec["stages_s"] = old.get("cells", []), old.get("stages_s", {})
    demo_dir = out / "demos"
    demo_key = {"episodes": cfg.episodes, "variety": cfg.variety, "demo_seed": cfg.demo_seed,
                "dyn_noise_episodes": cfg.dyn_noise_episodes}
    train_key = {**demo_key, "steps": cfg.steps, "dyn_steps": cfg.dyn_steps, "max_minutes": cfg.max_minutes,
                 "dim": cfg.dim, "horizon": cfg.horizon, **({"train": cfg.train} if cfg.train else {})}
    if not (demo_dir / "demos.npz").exists() or _stage_key(demo_dir) != demo_key:
        ts = time.time()
        log(f"demos: {cfg.episodes} scripted attempts (variety {cfg.variety})")
        ds, stats = collect_demos("door", cfg.episodes, seed=cfg.demo_seed, variety=cfg.variety)
        ds.save(demo_dir / "demos.npz")
        if cfg.dyn_noise_episodes > 0:
            collect_door_noise_transitions(cfg.dyn_noise_episodes).save(demo_dir / "dyn_extra.npz")
        atomic_write_json(demo_dir / "metrics.json", stats)
        atomic_write_json(demo_dir / "stage.json", demo_key)
        rec["stages_s"]["demos"] = time.time() - ts
        log(f"demos: {len(ds.lengths)} kept ({time.time() - ts:.0f}s)")
    ds = TrajectoryDataset.load(demo_dir)
    run_dir = out / "run"
    kinds = tuple(dict.fromkeys(MODEL_OF[m] for m in cfg.methods))
    bundle = None
    if (run_dir / "model.pt").exists() and _stage_key(run_dir) == train_key:
        bundle = torch.load(run_dir / "model.pt", weights_only=False)
    missing = tuple(k for k in kinds if bundle is None or k not in bundle["models"])
    if missing:  # train only the models this run lacks; trained ones (same key) are kept as they are
        ts = time.time()
        tc = TrainConfig(**{"steps": cfg.steps, "dyn_steps": cfg.dyn_steps, "dim": cfg.dim, "methods": missing,
                            "horizon": cfg.horizon, "max_seconds": 60.0 * cfg.max_minutes, **cfg.train})
        extra = demo_dir / "dyn_extra.npz"
        new = train_all(ds, tc, out=run_dir if bundle is None else None, log=log,
                        dyn_data=TrajectoryDataset.load(extra) if cfg.dyn_noise_episodes > 0 else None)
        if bundle is None:
            bundle = new
        else:
            from dexforge.diffusion.train import _save

            bundle["models"].update(new["models"])
            bundle["stats"].update({k: v for k, v in new["stats"].items() if k.split("_")[0] in missing})
            bundle["config"]["methods"] = list(dict.fromkeys([*bundle["config"]["methods"], *missing]))
            _save(bundle, run_dir)
        atomic_write_json(run_dir / "metrics.json", bundle["stats"])
        atomic_write_json(run_dir / "stage.json", train_key)
        rec["stages_s"]["train"] = rec["stages_s"].get("train", 0.0) + time.time() - ts
    rec["train_stats"] = bundle["stats"]
    done = {(c["task"], c["method"]) for c in rec["cells"]}
    ts = time.time()
    for task in cfg.tasks:
        for m in cfg.methods:
            if (task, m) in done:
                continue
            pc = PlanConfig(**{**cfg.plan, **(cfg.ours_plan if m == "ours" else {})})
            p = Planner(bundle, m, cfg=pc)
            spec = get_task(task)
            if cfg.episode_steps > 0:
                spec = replace(spec, episode_steps=cfg.episode_steps)
            r = evaluate(p, spec, seeds=cfg.seeds, tries=cfg.tries, keep_episodes=True)
            r["params"] = p.params
            r["loadavg"] = list(os.getloadavg())
            rec["cells"].append(r)
            log(f"{task} {m}: success {r['success_rate']:.2f} ghost {r['ghost_l2']} {r['control_hz']:.1f} Hz")
            atomic_write_json(rec_path, rec)
    rec["stages_s"]["eval_this_call"] = time.time() - ts
    rec.update(summarize(rec["cells"], cfg.methods, cfg.tasks))
    rec["bars"] = bars(rec)
    rec["paper_table2"] = {m: {"mean": PAPER_TABLE2[m], "std": PAPER_TABLE2_STD[m]} for m in cfg.methods}
    rec["loadavg_end"] = list(os.getloadavg())
    rec["wall_s_this_call"] = time.time() - t0
    rec["demo_stats"] = __import__("json").loads((demo_dir / "metrics.json").read_text())
    atomic_write_json(rec_path, rec)
    return rec
