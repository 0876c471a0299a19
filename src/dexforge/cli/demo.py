"""``dexforge demo``: build the demo scene, render three views and a short video, write a report."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from dexforge.cli._common import echo_json


def run_demo(out: Path, scene: Path | None = None, width: int = 640, height: int = 480, seconds: float = 2.0) -> dict:
    import mujoco
    import numpy as np

    from dexforge.render import RenderSettings, SceneRenderer, save_png, write_video
    from dexforge.report import RunDir, Section, write_report
    from dexforge.scene import dump_scene, load_scene
    from dexforge.scene.builder import build_scene
    from dexforge.scene.examples import demo_scene_path

    scene_path = Path(scene) if scene else demo_scene_path()
    run = RunDir(out)
    t0 = time.perf_counter()
    cfg = load_scene(scene_path)
    built = build_scene(cfg)
    build_s = time.perf_counter() - t0
    run.write_config({"command": "demo", "scene": str(scene_path), "width": width, "height": height,
                      "seconds": seconds})
    run.touch_transcript()
    (run.path / "task.yaml").write_text(dump_scene(cfg))
    data = built.make_data()
    renders = run.path / "renders"
    paths = []
    with SceneRenderer(built.model, RenderSettings(width, height)) as r:
        t1 = time.perf_counter()
        for cam in built.cameras:
            paths.append(save_png(renders / f"{cam}.png", r.rgb(data, cam)))
        render_s = time.perf_counter() - t1
        # a short clip: the hand curls its fingers half-way while the scene settles
        rob = built.robot
        hand = rob.group_index.get("hand", np.arange(len(rob.actuator_ids)))
        lo, hi = rob.joint_range[hand, 0], rob.joint_range[hand, 1]
        start = data.ctrl[rob.actuator_ids[hand]].copy()
        goal = np.clip(start + 0.35 * (hi - lo), lo, hi)
        frames = []
        steps = int(seconds * cfg.sim.control_hz)
        for k in range(steps):
            alpha = 0.5 - 0.5 * np.cos(np.pi * k / max(steps - 1, 1))
            data.ctrl[rob.actuator_ids[hand]] = start + alpha * (goal - start)
            for _ in range(built.frame_skip):
                mujoco.mj_step(built.model, data)
            frames.append(r.rgb(data, built.cameras[0]))
    video = write_video(renders / "demo.mp4", frames, fps=cfg.sim.control_hz)
    finite = bool(np.all(np.isfinite(data.qpos)))
    metrics = run.update_metrics(build_s=round(build_s, 4), render_3views_s=round(render_s, 4),
                                 nq=built.model.nq, nu=built.model.nu, objects=len(cfg.objects), finite_state=finite)
    report = write_report(
        run.path / "report.html",
        f"dexforge demo — {cfg.name}",
        [Section("Views", images=paths), Section("Finger curl", videos=[video]),
         Section("Scene", text=dump_scene(cfg))],
        summary=metrics,
    )
    return {"out": str(run.path), "renders": [str(p) for p in paths], "video": str(video),
            "report": str(report), **metrics}


def register(app: typer.Typer) -> None:
    @app.command("demo")
    def demo(
        out: Path = typer.Option(Path("runs/demo"), "--out", help="Run directory."),
        scene: Path = typer.Option(None, "--scene", help="Scene YAML (default: the packaged demo scene)."),
        width: int = typer.Option(640, "--width"),
        height: int = typer.Option(480, "--height"),
        seconds: float = typer.Option(2.0, "--seconds", help="Length of the demo clip."),
        json_out: bool = typer.Option(False, "--json"),
    ):
        """Build and render the demo scene (franka_leap + five objects) to PNGs, an MP4 and report.html."""
        result = run_demo(out, scene, width, height, seconds)
        if json_out:
            echo_json(result)
        else:
            for p in result["renders"]:
                typer.echo(p)
            typer.echo(result["video"])
            typer.echo(result["report"])
