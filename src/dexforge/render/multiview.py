"""Render a scene config's cameras to PNG files (used by ``dexforge scene render`` and the refine loop)."""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

from dexforge.render.offscreen import RenderSettings, SceneRenderer, save_png


def depth_to_png(depth: np.ndarray) -> np.ndarray:
    """[H, W] metres -> [H, W] uint8, near = bright."""
    d = depth.copy()
    finite = np.isfinite(d) & (d > 0)
    if not finite.any():
        return np.zeros(d.shape, np.uint8)
    lo, hi = np.percentile(d[finite], [1, 99])
    d = np.clip((hi - d) / max(hi - lo, 1e-6), 0, 1)
    return (d * 255).astype(np.uint8)


def seg_to_png(seg: np.ndarray) -> np.ndarray:
    """[H, W] geom ids -> [H, W, 3] uint8 with a stable colour per id."""
    rng = np.random.default_rng(0)
    palette = rng.integers(40, 255, size=(int(seg.max()) + 2, 3), dtype=np.uint8)
    palette[0] = 0  # background (id -1 -> index 0)
    return palette[seg + 1]


def render_scene_views(
    cfg,
    out_dir: str | os.PathLike,
    *,
    width: int = 640,
    height: int = 480,
    settle_s: float = 0.0,
    depth: bool = False,
    segmentation: bool = False,
    built=None,
    data: mujoco.MjData | None = None,
) -> dict[str, Path]:
    """Build (unless ``built`` is given), optionally settle, and write ``<camera>.png`` per camera."""
    from dexforge.scene.builder import build_scene

    built = built or build_scene(cfg)
    if data is None:
        data = built.make_data()
        nsteps = int(round(settle_s / built.model.opt.timestep))
        for _ in range(nsteps):
            mujoco.mj_step(built.model, data)
    out = Path(out_dir)
    paths: dict[str, Path] = {}
    with SceneRenderer(built.model, RenderSettings(width=width, height=height)) as r:
        for cam in built.cameras:
            paths[cam] = save_png(out / f"{cam}.png", r.rgb(data, cam))
            if depth:
                paths[f"{cam}_depth"] = save_png(out / f"{cam}_depth.png", depth_to_png(r.depth(data, cam)))
            if segmentation:
                paths[f"{cam}_seg"] = save_png(out / f"{cam}_seg.png", seg_to_png(r.segmentation(data, cam)))
    return paths
