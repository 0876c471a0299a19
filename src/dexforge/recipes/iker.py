"""The IKER pipeline: keypoints -> model-written program -> PPO from scratch on the keypoint reward -> replan.

Per stage: render the scene with the keypoints overlaid (``stage_<k>/overlay.png``), ask the model
(``keypoint_program``, or ``pose_program`` in pose mode) with the history of earlier images and programs,
sandbox-check and validate the program (``stage_<k>/program.py``), train a policy from scratch with the
batched PPO on :class:`~dexforge.keypoints.task.KeypointTask`, evaluate it on held-out randomized worlds
next to the untrained zero-action baseline, then carry world 0's final object poses into the next stage
(the executed outcome) and ask again; the model says done, or the stage budget runs out. A stage that fails
is planned again from the new state (the planner reads the state, not a script).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dexforge.keypoints.camera import IKER_CAMERA, with_camera
from dexforge.keypoints.programs import StageProgram, ask_keypoint_program, ask_pose_program
from dexforge.keypoints.proposal import KeypointSet, propose_keypoints
from dexforge.keypoints.task import KeypointTask, TaskConfig
from dexforge.keypoints.tracking import KeypointTracker
from dexforge.utils.io import atomic_write_json, atomic_write_text

ROBOTS = ("franka_gripper", "franka_leap", "ur10e_shadow")


@dataclass
class IkerConfig:
    """Budget and switches of one ``iker run``."""

    mode: str = "keypoint"
    """``keypoint`` (IKER) or ``pose`` (the pose baseline)."""
    robot: str | None = None
    """Robot override (``franka_gripper`` is the paper's; hand-on-arm robots get the same reward)."""
    num_envs: int = 32
    """Training worlds."""
    train_steps: int = 20_000
    """PPO env steps per stage (summed over worlds)."""
    eval_envs: int = 16
    """Held-out randomized evaluation worlds per stage."""
    max_stages: int = 4
    """Stage budget (stages + retries)."""
    episode_steps: int = 60
    """Control steps per episode."""
    image_size: tuple[int, int] = (640, 480)
    """Overlay image (width, height)."""
    seed: int = 0
    """Training seed; evaluation uses ``seed + 1000``."""
    progress: bool = False
    """PPO progress lines."""
    static: tuple[str, ...] = ()
    """Loose objects to treat as fixtures for keypoint proposal (keypoints on their upward surfaces)."""
    init_from: str | None = None
    """Policy directory to start from (policy reuse across configurations of one scenario); None: scratch."""


def _poses7(built, data) -> dict[str, np.ndarray]:
    return {n: np.concatenate([data.xpos[o.body_id], data.xquat[o.body_id]]) for n, o in built.objects.items()}


def _moved_scene(scene, poses: dict[str, np.ndarray]):
    """``scene`` with free objects at ``poses`` (name -> [x, y, z, qw, qx, qy, qz])."""
    out = scene.model_copy(deep=True)
    for o in out.objects:
        if o.name in poses and not o.fixed:
            o.pos = tuple(float(v) for v in poses[o.name][:3])
            o.quat = tuple(float(v) for v in poses[o.name][3:7])
    return out


def torch_load_steps(path: Path) -> int:
    """Env steps recorded in a PPO checkpoint."""
    import torch

    return int(torch.load(path, weights_only=False, map_location="cpu")["env_steps"])


PPO_DEFAULTS = dict(n_steps=16, batch_size=256, net_arch=[256, 128, 64], activation="elu", gamma=0.99,
                   learning_rate=5e-4, log_std_init=-0.7, ent_coef=0.0, threads=1)
"""IKER's PPO: the paper's 256-128-64 ELU MLP; 16 steps x N per update."""


def train_eval(scene, kps: KeypointSet, obj: str, ids: list[str], grasp: bool, targets: np.ndarray,
               cfg: IkerConfig, stage_dir: Path, *, target_pose: np.ndarray | None = None,
               starts: list[dict] | None = None) -> dict[str, Any]:
    """Train one policy from scratch (or from ``cfg.init_from``) on C configurations (``targets`` [C, k, 3],
    ``starts`` C dicts of start poses; C = 1 without ``starts``) and evaluate it on ``cfg.eval_envs`` held-out
    randomized worlds per configuration, next to the zero-action baseline on the same worlds."""
    from dexforge.learn.ppo import PPOConfig, load_policy, train

    targets = np.asarray(targets, float)
    targets = targets[None] if targets.ndim == 2 else targets
    C = len(targets)
    tc = TaskConfig(num_envs=cfg.num_envs, episode_steps=cfg.episode_steps, mode=cfg.mode)
    kw = dict(target_pose=target_pose if cfg.mode == "pose" else None, starts=starts)
    task = KeypointTask(scene, kps, obj, ids, targets, grasp, tc, seed=cfg.seed, **kw)
    t0 = time.perf_counter()
    start = 0
    if cfg.init_from:  # continue another stage's policy (same observation size): copy its checkpoint
        import shutil

        from dexforge.learn.ppo import CHECKPOINT

        (stage_dir / "policy").mkdir(parents=True, exist_ok=True)
        shutil.copy(Path(cfg.init_from) / CHECKPOINT, stage_dir / "policy" / CHECKPOINT)
        start = int(torch_load_steps(stage_dir / "policy" / CHECKPOINT))
    res = train(task, PPOConfig(**PPO_DEFAULTS), stage_dir / "policy", total_env_steps=start + cfg.train_steps,
                seed=cfg.seed, progress=cfg.progress, resume=bool(cfg.init_from))
    train_s = time.perf_counter() - t0
    ev_cfg = TaskConfig(**{**asdict(tc), "num_envs": cfg.eval_envs * C, "reward": tc.reward})
    ev = KeypointTask(scene, kps, obj, ids, targets, grasp, ev_cfg, seed=cfg.seed + 1000, auto_reset=False, **kw)
    zero = ev.rollout(lambda o: np.zeros((len(o), 6)), seed=cfg.seed + 1000)
    out = ev.rollout(load_policy(stage_dir / "policy"), seed=cfg.seed + 1000)
    hist = res.history
    per = [np.flatnonzero(ev.config_of == c) for c in range(C)]
    return {"train_seconds": round(train_s, 2), "env_steps": res.new_env_steps, "init_from": cfg.init_from,
            "configs": C, "sps": round(res.new_env_steps / max(train_s, 1e-9), 1),
            "success_rate": float(out["success"].mean()), "zero_action_success_rate": float(zero["success"].mean()),
            "mean_keypoint_distance": float(out["distance"].mean()),
            "zero_action_mean_keypoint_distance": float(zero["distance"].mean()),
            "per_config_success": [float(out["success"][w].mean()) for w in per],
            "reward_first": hist[0].get("reward/total") if hist else None,
            "reward_last": hist[-1].get("reward/total") if hist else None, "_eval": out, "_zero": zero,
            "_worlds": per}


def _train_eval(scene, kps: KeypointSet, prog: StageProgram, cfg: IkerConfig, stage_dir: Path) -> dict[str, Any]:
    targets = np.array([prog.targets[i] for i in prog.ids]) if prog.targets else np.zeros((len(prog.ids), 3))
    res = train_eval(scene, kps, prog.object, prog.ids, prog.grasp, targets, cfg, stage_dir,
                     target_pose=prog.target_pose)
    for k in ("_zero", "_worlds", "per_config_success", "configs"):
        res.pop(k)
    return res


def run_iker(instruction: str, scene, out_dir, client, cfg: IkerConfig | None = None, *,
             reuse: dict[int, str] | None = None) -> dict[str, Any]:
    """Run IKER on ``scene`` (a :class:`~dexforge.scene.config.SceneConfig`) for ``instruction``; writes
    ``metrics.json``, ``stage_<k>/`` (overlay, program, policy) and ``report.html`` under ``out_dir``.

    ``reuse``: stage number -> a policy directory that stage starts from (the bench's policy reuse)."""
    from dexforge.keypoints.overlay import ghost_robot, render_overlay
    from dexforge.render.offscreen import RenderSettings, SceneRenderer, save_png
    from dexforge.report.html import Section, write_report
    from dexforge.scene.builder import build_scene

    cfg = cfg or IkerConfig()
    if cfg.mode not in ("keypoint", "pose"):
        from dexforge.errors import ConfigError

        raise ConfigError(f"unknown mode '{cfg.mode}' (keypoint, pose)", "mode")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scene = with_camera(scene)
    if cfg.robot:
        scene = scene.model_copy(deep=True)
        scene.robot.name = cfg.robot
    scene.instruction = instruction
    import yaml

    from dexforge.scene.io import save_scene

    atomic_write_text(out / "config.yaml", yaml.safe_dump({"instruction": instruction, "scene": "scene.yaml",
                                                           "iker": {**asdict(cfg), "image_size": list(cfg.image_size),
                                                                    "static": list(cfg.static)}}))
    save_scene(scene, out / "scene.yaml")
    t_start = time.perf_counter()
    built = build_scene(scene)
    data = built.make_data()
    w, h = cfg.image_size
    kps = propose_keypoints(built, data, IKER_CAMERA.name, w, h, static=set(cfg.static))
    tracker = KeypointTracker(kps)
    owners = dict(zip(kps.ids, kps.objects, strict=True))
    stages, history, sections, done = [], [], [], False
    current = scene
    last_eval = None
    for k in range(cfg.max_stages):
        sd = out / f"stage_{k + 1}"
        sd.mkdir(exist_ok=True)
        built = build_scene(current)
        data = built.make_data()
        pts = tracker.world_from_data(built, data)
        kp = tracker.as_dict(pts)
        renderer = SceneRenderer(ghost_robot(built), RenderSettings(w, h))
        try:
            img = render_overlay(renderer, built, data, IKER_CAMERA.name, pts, kps.ids, kps.objects)
        finally:
            renderer.close()
        save_png(sd / "overlay.png", img)
        poses = _poses7(built, data)
        if cfg.mode == "keypoint":
            prog = ask_keypoint_program(client, instruction, kp, owners, built, poses, image=img, history=history)
        else:
            prog = ask_pose_program(client, instruction, kp, owners, built, poses, image=img)
            if k > 0 and stages and stages[-1]["success_world0"]:
                prog.done = True
        atomic_write_text(sd / "program.py", prog.code)
        if prog.done:
            done = True
            sections.append(Section(f"stage {k + 1}: done", text=prog.code, images=[sd / "overlay.png"]))
            break
        from dataclasses import replace

        stage_cfg = replace(cfg, init_from=(reuse or {}).get(k + 1, cfg.init_from))
        res = _train_eval(current, kps, prog, stage_cfg, sd)
        ev = res.pop("_eval")
        last_eval = (ev, prog)
        ok0 = bool(ev["success"][0])
        row = {"stage": k + 1, "object": prog.object, "grasp": prog.grasp, "success_world0": ok0,
               "policy": str(sd / "policy"), **res}
        stages.append(row)
        atomic_write_json(sd / "result.json", row)
        history.append({"code": prog.code, "object": prog.object, "grasp": prog.grasp, "success": ok0, "image": img})
        sections.append(Section(f"stage {k + 1}: {prog.object} ({'grasp' if prog.grasp else 'push'})",
                                text=prog.code, images=[sd / "overlay.png"], table=[{k2: v for k2, v in row.items()}]))
        current = _moved_scene(current, {n: p[0] for n, p in ev["poses"].items()})
        if cfg.mode == "pose":
            done = ok0
            if ok0:
                break
    episodes = []
    if last_eval is not None:
        ev, prog = last_eval
        for i in range(len(ev["distance"])):
            episodes.append({"success": bool(ev["success"][i]), "mean_keypoint_distance": float(ev["distance"][i]),
                             "final_object_poses": {n: [float(x) for x in p[i]] for n, p in ev["poses"].items()}})
    metrics = {"instruction": instruction, "mode": cfg.mode, "robot": scene.robot.name, "done": done,
               "success_rate": float(np.mean([e["success"] for e in episodes])) if episodes else float(done),
               "stages": stages, "episodes": episodes, "wall_seconds": round(time.perf_counter() - t_start, 2),
               "keypoints": kps.to_dict()}
    atomic_write_json(out / "metrics.json", metrics)
    write_report(out / "report.html", f"IKER: {instruction}", sections,
                 summary={k: metrics[k] for k in ("mode", "robot", "done", "success_rate", "wall_seconds")})
    return metrics
