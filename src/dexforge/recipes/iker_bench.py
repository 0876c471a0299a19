"""``dexforge iker bench``: IKER Table I's simulation columns (4 scenarios x {keypoint, pose}) and the chain.

Per scenario and mode, every one of the 10 configurations is rendered and the model writes its program
(``config_<i>/stage_<k>/overlay.png``, ``program.py``); the programs that move the same object the same way
form a group, and one policy per group is trained with PPO from scratch on all of the group's
configurations at once (world w plays configuration w mod C; the observation carries the targets), then
evaluated on ``eval_envs`` held-out randomized worlds per configuration, next to zero actions on the same
worlds. Success: mean keypoint distance < 5 cm after release and settling. The chain repeats this per
round (re-render, the model sees its history, writes the next program or says done) for up to 5 rounds;
a configuration has done k steps when k distinct objects' stages succeeded in the executed world (its first evaluation world,
whose final state starts the next round). Rows are written to ``out/bench.json`` as they finish (a rerun
skips finished rows).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dexforge.recipes.iker import IkerConfig, _moved_scene, _poses7, train_eval
from dexforge.recipes.iker_scenarios import CHAIN, SCENARIOS
from dexforge.utils.io import atomic_write_json, atomic_write_text


@dataclass
class BenchConfig:
    """Budget of one bench run."""

    configs: int = 10
    """Configurations per scenario (the paper: 10)."""
    train_steps: int = 60_000
    """PPO env steps per policy (one policy per scenario, mode and moved object, over its configurations) for
    rows that ``budget`` does not list."""
    budget: dict[str, int] = field(default_factory=lambda: dict(DEFAULT_BUDGET))
    """Row (``<scenario>/<mode>`` or ``chain``) -> PPO env steps per policy of that row."""
    num_envs: int = 60
    """Training worlds (spread over the configurations)."""
    eval_envs: int = 8
    """Evaluation worlds per configuration."""
    modes: tuple[str, ...] = ("keypoint", "pose")
    chain: bool = True
    scenarios: tuple[str, ...] = tuple(SCENARIOS)
    chain_rounds: int = 5
    """Chain stage budget (3 stages + 2 retries, a failed stage is planned again from the new state)."""

    def steps(self, row: str) -> int:
        """PPO env steps per policy of ``row`` (``shoe_push/keypoint``, ``chain``)."""
        return int(self.budget.get(row, self.train_steps))


DEFAULT_BUDGET = {"book_push/keypoint": 100_000, "chain": 40_000, **{f"{n}/pose": 30_000 for n in SCENARIOS}}
"""The default bench's budgets other than ``train_steps`` (sized for ~25 min of one core, see docs/iker.md):
book push at 100k (0.42 at 60k, 0.93 at 100k), the chain's rounds at 40k, the pose baseline rows at half."""


class _Config:
    """One configuration's state across rounds."""

    def __init__(self, scene, camera: str, size: tuple[int, int]):
        from dexforge.keypoints.camera import with_camera
        from dexforge.keypoints.proposal import propose_keypoints
        from dexforge.keypoints.tracking import KeypointTracker
        from dexforge.scene.builder import build_scene

        self.scene = with_camera(scene)
        built = build_scene(self.scene)
        self.kps = propose_keypoints(built, built.make_data(), camera, *size)
        self.tracker = KeypointTracker(self.kps)
        self.owners = dict(zip(self.kps.ids, self.kps.objects, strict=True))
        self.history: list[dict] = []
        self.done = False
        self.placed: set[str] = set()  # objects whose stage succeeded in the executed world


def _ask(c: _Config, client, mode: str, d: Path, size) -> tuple[Any, np.ndarray | None, dict, np.ndarray]:
    """Render, ask, save; returns (program, the mover's target pose [7] or None when done, start poses of the
    free objects, the overlay image)."""
    from dexforge.keypoints.camera import IKER_CAMERA
    from dexforge.keypoints.overlay import ghost_robot, render_overlay
    from dexforge.keypoints.pose import target_pose_from_keypoints
    from dexforge.keypoints.programs import ask_keypoint_program, ask_pose_program
    from dexforge.render.offscreen import RenderSettings, SceneRenderer, save_png
    from dexforge.scene.builder import build_scene

    built = build_scene(c.scene)
    data = built.make_data()
    pts = c.tracker.world_from_data(built, data)
    kp = c.tracker.as_dict(pts)
    r = SceneRenderer(ghost_robot(built), RenderSettings(*size))
    try:
        img = render_overlay(r, built, data, IKER_CAMERA.name, pts, c.kps.ids, c.kps.objects)
    finally:
        r.close()
    d.mkdir(parents=True, exist_ok=True)
    save_png(d / "overlay.png", img)
    poses = _poses7(built, data)
    if mode == "keypoint":
        prog = ask_keypoint_program(client, c.scene.instruction, kp, c.owners, built, poses, image=img,
                                    history=c.history)
    else:
        prog = ask_pose_program(client, c.scene.instruction, kp, c.owners, built, poses, image=img)
    atomic_write_text(d / "program.py", prog.code)
    starts = {n: p for n, p in poses.items() if built.objects[n].free_qpos_adr is not None}
    if prog.done:
        return prog, None, starts, img
    if mode == "pose":
        return prog, prog.target_pose, starts, img
    cur = np.array([kp[i] for i in prog.ids])
    tgt = np.array([prog.targets[i] for i in prog.ids])
    return prog, target_pose_from_keypoints(poses[prog.object], cur, tgt), starts, img


def _round(cs: list[_Config], active: list[int], client, mode: str, out: Path, k: int, cfg: BenchConfig,
           progress, steps: int) -> dict[int, dict]:
    """One stage for every active configuration: ask, group, train, evaluate, move on. Returns per config."""
    from dexforge.keypoints.pose import keypoints_at_pose

    size = (640, 480)
    asked, groups = {}, {}
    for i in active:
        prog, tp, starts, img = _ask(cs[i], client, mode, out / f"config_{i}" / f"stage_{k}", size)
        if tp is None:
            cs[i].done = True
            continue
        asked[i] = (prog, tp, starts, img)
        groups.setdefault((prog.object, prog.grasp), []).append(i)
    results: dict[int, dict] = {}
    for (obj, grasp), members in groups.items():
        first = cs[members[0]]
        ids = first.kps.of(obj)
        local = first.kps.local[first.kps.index(ids)]
        tps = np.array([asked[i][1] for i in members])  # [C, 7]
        targets = np.array([keypoints_at_pose(local, tp) for tp in tps])  # [C, k, 3]
        starts = [asked[i][2] for i in members]
        ic = IkerConfig(mode=mode, num_envs=max(cfg.num_envs, len(members)), train_steps=steps,
                        eval_envs=cfg.eval_envs)
        gdir = out / f"stage_{k}_{obj}_{'grasp' if grasp else 'push'}"
        t0 = time.perf_counter()
        res = train_eval(first.scene, first.kps, obj, ids, grasp, targets, ic, gdir,
                         target_pose=tps if mode == "pose" else None, starts=starts)
        ev, zero, worlds = res.pop("_eval"), res.pop("_zero"), res.pop("_worlds")
        atomic_write_json(gdir / "result.json", {**res, "members": members})
        for j, i in enumerate(members):
            w = worlds[j]
            ok0 = bool(ev["success"][w[0]])
            results[i] = {"success_rate": float(ev["success"][w].mean()), "zero": float(zero["success"][w].mean()),
                          "worlds": len(w), "successes": int(ev["success"][w].sum()), "success_world0": ok0}
            prog = asked[i][0]
            cs[i].history.append({"code": prog.code, "object": obj, "grasp": grasp, "success": ok0,
                                  "image": asked[i][3]})
            cs[i].scene = _moved_scene(cs[i].scene, {n: p[w[0]] for n, p in ev["poses"].items()})
            if ok0:
                cs[i].placed.add(obj)
        progress(f"[iker bench] {out.parent.name}/{out.name} stage {k} {obj} ({'grasp' if grasp else 'push'}), {len(members)} "
                 f"configs: success {res['success_rate']:.2f} (zero action {res['zero_action_success_rate']:.2f}), "
                 f"{res['env_steps']} steps, {time.perf_counter() - t0:.0f} s")
    return results


def _scenario_row(name: str, mode: str, out: Path, client, cfg: BenchConfig, progress) -> dict[str, Any]:
    from dexforge.keypoints.camera import IKER_CAMERA

    sc = SCENARIOS[name]
    t0, c0 = time.perf_counter(), time.process_time()
    steps = cfg.steps(f"{name}/{mode}")
    cs = [_Config(sc.config(i), IKER_CAMERA.name, (640, 480)) for i in range(cfg.configs)]
    res = _round(cs, list(range(cfg.configs)), client, mode, out / name / mode, 1, cfg, progress, steps)
    missing = [i for i in range(cfg.configs) if i not in res]
    if missing:
        raise RuntimeError(f"{name}: the model found configs {missing} done before any stage")
    n = sum(r["worlds"] for r in res.values())
    return {"scenario": name, "mode": mode, "success_rate": round(sum(r["successes"] for r in res.values()) / n, 3),
            "episodes": n, "configs": cfg.configs,
            "zero_action_success_rate": round(sum(r["zero"] * r["worlds"] for r in res.values()) / n, 3),
            "per_config": [round(res[i]["success_rate"], 3) for i in range(cfg.configs)], "paper": sc.paper[mode],
            "train_steps": steps, **_clock(t0, c0, cfg.configs)}


def _chain_row(out: Path, client, cfg: BenchConfig, progress) -> dict[str, Any]:
    from dexforge.keypoints.camera import IKER_CAMERA

    t0, c0 = time.perf_counter(), time.process_time()
    steps = cfg.steps("chain")
    cs = [_Config(CHAIN.config(i), IKER_CAMERA.name, (640, 480)) for i in range(cfg.configs)]
    by_round = []  # per_step after each round
    for k in range(1, cfg.chain_rounds + 1):
        active = [i for i, c in enumerate(cs) if not c.done]
        if not active:
            break
        _round(cs, active, client, "keypoint", out / "chain", k, cfg, progress, steps)
        by_round.append([sum(1 for c in cs if len(c.placed) > j) for j in range(3)])
    per_step = by_round[-1] if by_round else [0, 0, 0]
    return {"scenario": "chain", "mode": "keypoint", "per_step": per_step, "per_step_by_round": by_round,
            "rounds": cfg.chain_rounds, "configs": cfg.configs,
            "done": sum(c.done for c in cs), "paper": [8, 5, 4], "train_steps": steps, **_clock(t0, c0, cfg.configs)}


def _clock(t0: float, c0: float, configs: int) -> dict[str, float]:
    """Wall and CPU seconds since ``t0``/``c0`` (CPU: this process; one thread, so on an idle core the wall
    time), and wall seconds per task (configuration)."""
    wall = time.perf_counter() - t0
    return {"wall_seconds": round(wall, 1), "cpu_seconds": round(time.process_time() - c0, 1),
            "wall_seconds_per_task": round(wall / configs, 1)}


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
    progress("[iker bench] PPO env steps per policy: " + ", ".join(
        f"{n if n == 'chain' else f'{n}/{m}'} {cfg.steps(n if n == 'chain' else f'{n}/{m}')}" for n, m in jobs))
    for name, mode in jobs:
        if any(r["scenario"] == name and r["mode"] == mode for r in rows):
            continue
        if name == "chain":
            row = _chain_row(out, client, cfg, progress)
        else:
            row = _scenario_row(name, mode, out, client, cfg, progress)
        rows.append(row)
        atomic_write_json(path, rows)
    return rows

