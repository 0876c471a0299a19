"""Render a scene config's cameras to PNG files (used by ``dexforge scene render`` and the refine loop).

With ``fit=True`` every camera keeps its viewing direction but moves along it, and re-aims, so that the
world bounding boxes of all scene objects fill the image with a margin (:func:`fit_camera_positions`): the
critic sees every object it judges, wherever the scene put it (a rotated cabinet at the table's edge was
half outside two of the fixed preset views).
"""

from __future__ import annotations

import math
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


FIT_MARGIN = 0.12
"""Fraction of the half-image kept free around the objects' projected bounds."""
FIT_MIN_DISTANCE_M = 0.45
"""Closest a fitted camera gets to the objects' centre (one small object still shows the hand's context)."""


def object_corners(built, data: mujoco.MjData) -> np.ndarray:
    """[8 G, 3] world corners of every object geom's bounding box (G geoms of all scene objects)."""
    model = built.model
    geoms = [int(g) for obj in built.objects.values() for g in obj.geom_ids]
    if not geoms:
        return np.zeros((0, 3))
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)  # [8, 3]
    out = []
    for g in geoms:
        aabb = model.geom_aabb[g]  # [6]: centre, half sizes in the geom frame
        local = aabb[:3] + signs * aabb[3:]  # [8, 3]
        out.append(data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T)
    return np.concatenate(out)  # [8 G, 3]


def fit_camera_positions(built, data: mujoco.MjData, *, width: int, height: int, margin: float = FIT_MARGIN,
                         min_distance: float = FIT_MIN_DISTANCE_M) -> dict[str, np.ndarray]:
    """Camera name -> world position [3] that frames every object, keeping each camera's orientation.

    The camera looks along ``f`` (its -z axis) with right ``r`` and up ``u``. Placed at ``c - t f`` (``c`` the
    centre of the objects' world box), a corner ``q`` with ``v = q - c`` has depth ``v.f + t`` and must satisfy
    ``|v.r| <= (1 - margin) tan(fovx/2) (v.f + t)`` (and the same with ``u``, ``fovy``); ``t`` is the smallest
    distance meeting this for every corner, at least ``min_distance``.
    """
    corners = object_corners(built, data)  # [K, 3]
    out: dict[str, np.ndarray] = {}
    if len(corners) == 0:
        return out
    centre = 0.5 * (corners.min(axis=0) + corners.max(axis=0))  # [3]
    v = corners - centre  # [K, 3]
    model = built.model
    for name in built.cameras:
        cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
        rot = data.cam_xmat[cid].reshape(3, 3)  # columns: right, up, backward
        right, up, fwd = rot[:, 0], rot[:, 1], -rot[:, 2]
        tan_y = math.tan(math.radians(float(model.cam_fovy[cid])) / 2) * (1 - margin)
        tan_x = tan_y * width / height
        t = max(min_distance, float(np.max(np.abs(v @ right) / tan_x - v @ fwd)),
                float(np.max(np.abs(v @ up) / tan_y - v @ fwd)))
        out[name] = centre - t * fwd
    return out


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
    fit: bool = False,
) -> dict[str, Path]:
    """Build (unless ``built`` is given), optionally settle, and write ``<camera>.png`` per camera.

    ``fit`` frames every object in every view (:func:`fit_camera_positions`); else the cameras stay where
    the scene config puts them."""
    from dexforge.scene.builder import build_scene

    built = built or build_scene(cfg)
    if data is None:
        data = built.make_data()
        nsteps = int(round(settle_s / built.model.opt.timestep))
        for _ in range(nsteps):
            mujoco.mj_step(built.model, data)
    out = Path(out_dir)
    paths: dict[str, Path] = {}
    if fit:
        mujoco.mj_kinematics(built.model, data)
    fitted = fit_camera_positions(built, data, width=width, height=height) if fit else {}
    saved = data.cam_xpos.copy()  # [C, 3]
    with SceneRenderer(built.model, RenderSettings(width=width, height=height)) as r:
        for cam in built.cameras:
            if cam in fitted:  # the renderer reads the camera pose from data: move it for this view only
                data.cam_xpos[mujoco.mj_name2id(built.model, mujoco.mjtObj.mjOBJ_CAMERA, cam)] = fitted[cam]
            paths[cam] = save_png(out / f"{cam}.png", r.rgb(data, cam))
            if depth:
                paths[f"{cam}_depth"] = save_png(out / f"{cam}_depth.png", depth_to_png(r.depth(data, cam)))
            if segmentation:
                paths[f"{cam}_seg"] = save_png(out / f"{cam}_seg.png", seg_to_png(r.segmentation(data, cam)))
    data.cam_xpos[:] = saved
    return paths
