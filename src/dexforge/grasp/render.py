"""PNG renders of synthesized grasps: the hand at q next to the object, seen from two sides, with the
activation point marked (a green sphere) — one image per grasp (two views side by side)."""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

from dexforge.grasp.functional import FunctionalGrasp
from dexforge.grasp.hand import hand_object

VIEWS = ((135.0, -25.0), (-45.0, -25.0))
"""(azimuth, elevation) in degrees of the two free cameras."""


def render_grasps(grasps: list[FunctionalGrasp], out_dir: str | os.PathLike, *, p_act=None,
                  width: int = 320, height: int = 240) -> list[Path]:
    """Write ``grasp_<i>.png`` per grasp into ``out_dir``; returns the paths. All grasps of one object."""
    from dexforge.render.offscreen import save_png

    if not grasps:
        return []
    h = hand_object(grasps[0].object_id, grasps[0].table)
    m = h.model
    if width > m.vis.global_.offwidth or height > m.vis.global_.offheight:
        raise ValueError(f"{width}x{height} exceeds the offscreen buffer {m.vis.global_.offwidth}x"
                         f"{m.vis.global_.offheight}")
    m.vis.headlight.ambient[:] = (0.45, 0.45, 0.45)  # the grasp model has no lights of its own
    m.vis.headlight.diffuse[:] = (0.65, 0.65, 0.65)
    d = mujoco.MjData(m)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = h.object_com
    cam.distance = 0.45
    mark = np.asarray(p_act, float) if p_act is not None else h.site("activation")[0]
    paths = []
    renderer = mujoco.Renderer(m, height=height, width=width)
    try:
        for i, g in enumerate(grasps):
            if g.object_id != h.object_id:
                raise ValueError(f"grasp {i} is of '{g.object_id}', not '{h.object_id}'")
            d.qpos[:] = m.qpos0
            d.qpos[h.free_qadr:h.free_qadr + 7] = g.q[:7]
            d.qpos[h.joint_qadr] = g.q[7:]
            mujoco.mj_forward(m, d)
            views = []
            for az, el in VIEWS:
                cam.azimuth, cam.elevation = az, el
                renderer.update_scene(d, camera=cam)
                _add_marker(renderer.scene, mark)
                views.append(renderer.render().copy())
            paths.append(save_png(out / f"grasp_{i}.png", np.concatenate(views, axis=1)))
    finally:
        renderer.close()
    return paths


def _add_marker(scene: mujoco.MjvScene, pos: np.ndarray) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.005, 0, 0]),
                        pos, np.eye(3).reshape(-1), np.array([0.1, 0.9, 0.1, 1.0], dtype=np.float32))
    scene.ngeom += 1


__all__ = ["VIEWS", "render_grasps"]
