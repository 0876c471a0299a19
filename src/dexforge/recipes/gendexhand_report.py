"""Reporting: training curves (PNG), one rollout video (MP4) and ``report.html`` of a ``dexforge run``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from dexforge.recipes.gendexhand import TaskRunner


def _curve_png(path: Path, series: dict[str, list[float]], title: str) -> Path:
    """Training curves per logged reward term and the success rate (matplotlib, Agg backend)."""
    from dexforge.errors import require

    matplotlib = require("matplotlib", "rl")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    rewards = {k: v for k, v in series.items() if k.startswith("reward/") and len(v) > 0}
    success = series.get("rollout/success_rate", [])
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), dpi=100)
    for key, ys in rewards.items():
        axes[0].plot(np.arange(1, len(ys) + 1), ys, label=key.removeprefix("reward/"), lw=1.4)
    axes[0].set_title(f"{title}: reward terms (mean per step)", fontsize=9)
    axes[0].set_xlabel("PPO update")
    if rewards:
        axes[0].legend(fontsize=7, loc="best")
    axes[1].plot(np.arange(1, len(success) + 1), success, color="tab:green", lw=1.6)
    axes[1].set_ylim(-0.05, 1.05)
    axes[1].set_title("success rate (training rollouts)", fontsize=9)
    axes[1].set_xlabel("PPO update")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    import os

    os.replace(tmp, path)
    return path


def rl_share_section(rows: list[dict[str, Any]]):
    from dexforge.recipes.gendexhand_train import rl_share
    from dexforge.report.html import Section

    table = rl_share(rows)
    text = ("RL's share: each RL stage's success rate with the primitive prior alone (zero residual) next to the "
            "trained residual policy, on the same start worlds." if table else
            "No RL stage ran with a prior (motion planning only, or --prior none).")
    return Section("RL's share (prior alone vs after PPO)", text=text, table=table or None)


def write_run_report(out: Path, runner: TaskRunner, res: dict[str, Any]) -> dict[str, Any]:
    """Curves (PNG), one rollout video (MP4) and ``report.html`` in ``out``."""
    import mujoco

    from dexforge.render import RenderSettings, SceneRenderer, write_video
    from dexforge.report.html import Section, write_report

    art = out / "artifacts"
    art.mkdir(parents=True, exist_ok=True)
    images, videos = [], []
    for k, rs in enumerate(runner.stages):
        tj = runner.stage_dir(k) / "training.json"
        if tj.is_file():
            hist = json.loads(tj.read_text())["history"]
            keys = sorted({key for h in hist for key in h if key.startswith("reward/") or key == "rollout/success_rate"})
            series = {key: [h.get(key, np.nan) for h in hist] for key in keys}
            series = {key: [v for v in vals if np.isfinite(v)] for key, vals in series.items()}
            images.append(_curve_png(art / f"curve_{k:02d}_{rs.name}.png", series, rs.name))
    chain = runner.chain(min(runner.sim.num_envs, 8), record=True)
    eps = list(chain["_trajs"].values())
    if eps:
        states = np.concatenate([eps[0][0]["states"]] + [p["states"][1:] for p in eps[0][1:]])
    else:  # no success: show the first stage's attempt from a reset
        states = runner._reset_pool(1)
    model = runner.sim.model
    data = mujoco.MjData(model)
    cams = [c.name for c in runner.cfg.camera_configs()]
    frames = []
    with SceneRenderer(model, RenderSettings(width=320, height=240)) as r:
        for s in states[:: max(1, len(states) // 150)]:
            mujoco.mj_setState(model, data, s, mujoco.mjtState.mjSTATE_INTEGRATION)
            mujoco.mj_forward(model, data)
            # every camera side by side: one view is usually occluded by the arm
            frames.append(np.concatenate([r.rgb(data, cam) for cam in cams], axis=1))
    videos.append(write_video(art / "rollout.mp4", frames, fps=20))
    ev = res["eval"]
    sections = [
        Section("Evaluation", text=f"success rate {ev['success_rate']:.3f} over {ev['episodes']} chained episodes",
                table=ev["per_stage"]),
        rl_share_section(res["train"]["stages"]),
        Section("Training", table=[{k: v for k, v in r.items() if k != "plan_failures"} for r in res["train"]["stages"]],
                images=images),
        Section("Rollout" + (" (successful)" if eps else " (no successful episode; first attempt)"), videos=videos),
        Section("Generated code", links=[p for k in range(len(runner.stages))
                                         for p in sorted(runner.stage_dir(k).glob("*.py"))]),
    ]
    if "collect" in res:
        sections.append(Section("Dataset", table=[res["collect"]]))
    from dexforge.tasks.report import generation_sections

    sections = generation_sections(runner.task_dir) + sections  # instruction, substitutions, refine rounds
    rep = write_report(out / "report.html", f"dexforge run: {runner.cfg.instruction}", sections,
                       summary={"mode": runner.opts.mode, "success_rate": ev["success_rate"],
                                "seconds": res.get("seconds", 0.0)})
    return {"report": str(rep), "video": str(videos[0]), "curves": [str(p) for p in images]}
