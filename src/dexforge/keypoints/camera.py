"""The overlay camera: where it is, and the pinhole projection of world points into its image.

IKER's prompt describes the image with +x forward drawn upward and +y to the left, so the overlay camera
looks from behind the robot over the table, tilted down (:data:`IKER_CAMERA`). Projection uses MuJoCo's
camera convention (the camera looks along its -z axis, +x right, +y up) and the model's ``fovy``.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from dexforge.scene.config import CameraConfig, SceneConfig

IKER_CAMERA = CameraConfig(name="iker_view", pos=(-0.6, 0.0, 1.25), lookat=(0.08, 0.0, 0.0), fovy=45.0)
"""Behind and above the robot base, looking forward and down: image up ~ +x, image left ~ +y."""


def with_camera(cfg: SceneConfig, camera: CameraConfig = IKER_CAMERA) -> SceneConfig:
    """``cfg`` with the overlay camera added (a copy; unchanged when a camera of that name exists)."""
    names = [c if isinstance(c, str) else c.name for c in cfg.cameras]
    if camera.name in names:
        return cfg
    out = cfg.model_copy(deep=True)
    out.cameras = [*cfg.cameras, camera]
    return out


def project(model: mujoco.MjModel, data: mujoco.MjData, camera: str, points: np.ndarray, width: int,
            height: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (u right, v down) [K, 2] of world ``points`` [K, 3], and a visible mask [K]
    (in front of the camera and inside the image)."""
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cid < 0:
        raise KeyError(f"no camera '{camera}' in the model")
    pos = data.cam_xpos[cid]  # [3]
    rot = data.cam_xmat[cid].reshape(3, 3)  # columns: camera x, y, z in world
    p = (np.asarray(points, dtype=float) - pos) @ rot  # [K, 3] camera frame
    depth = -p[:, 2]
    f = 0.5 * height / math.tan(math.radians(float(model.cam_fovy[cid])) / 2)
    safe = np.where(depth > 1e-6, depth, 1e-6)
    u = width / 2 + f * p[:, 0] / safe
    v = height / 2 - f * p[:, 1] / safe
    uv = np.stack([u, v], -1)  # [K, 2]
    visible = (depth > 1e-3) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
    return uv, visible
