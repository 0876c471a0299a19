"""Pixel <-> 3D for MuJoCo cameras: pinhole projection, depth unprojection and surface normals.

MuJoCo cameras look along their local -z with +x right and +y up; images have (0, 0) at the top-left, u
growing right and v growing down. With vertical field of view ``fovy`` and an H x W image the focal length
in pixels is ``f = (H / 2) / tan(fovy / 2)`` (square pixels), and a camera-frame point ``(x, y, z)``
(``z < 0`` in front) lands at ``u = W / 2 + f x / -z - 0.5``, ``v = H / 2 - f y / -z - 0.5`` (pixel centres at
integer coordinates). The depth render gives ``d = -z`` (distance from the camera plane), so a pixel and its
depth unproject to ``x = (u + 0.5 - W / 2) d / f``, ``y = -(v + 0.5 - H / 2) d / f``, ``z = -d``.

The surface normal at a pixel is the least-squares plane through the unprojected pixels of a small window
that lie on the same geom (segmentation) and within ``max_jump`` of the centre's depth, oriented towards the
camera. CoDex's actuation direction is ``d = -normal`` (:func:`surface_point`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dexforge.errors import RenderError


@dataclass(frozen=True)
class Camera:
    """A camera's pose and intrinsics at one state (world frame)."""

    pos: np.ndarray  # [3]
    mat: np.ndarray  # [3, 3] columns: camera x (right), y (up), z (backwards) in world coordinates
    fovy: float
    """Vertical field of view (degrees)."""
    width: int
    height: int

    @property
    def focal(self) -> float:
        """Focal length in pixels."""
        return (self.height / 2) / np.tan(np.deg2rad(self.fovy) / 2)

    def as_dict(self) -> dict:
        """JSON-ready form (what the offline pointing responder receives as context)."""
        return {"pos": self.pos.tolist(), "mat": self.mat.tolist(), "fovy": self.fovy, "width": self.width,
                "height": self.height}

    @classmethod
    def from_dict(cls, d: dict) -> Camera:
        return cls(np.asarray(d["pos"], float), np.asarray(d["mat"], float), float(d["fovy"]), int(d["width"]),
                   int(d["height"]))


def camera_at(model: mujoco.MjModel, data: mujoco.MjData, camera: str | int, width: int, height: int) -> Camera:
    """The camera ``camera`` of ``model`` at ``data``'s state (``mj_forward``/``mj_kinematics`` done)."""
    cid = camera if isinstance(camera, int) else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cid < 0:
        raise RenderError(f"unknown camera '{camera}'")
    return Camera(data.cam_xpos[cid].copy(), data.cam_xmat[cid].reshape(3, 3).copy(), float(model.cam_fovy[cid]),
                  int(width), int(height))


def project(cam: Camera, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points [P, 3] -> pixels [P, 2] (u, v) and depths [P] (``-z`` in the camera frame)."""
    p = (np.asarray(points, float).reshape(-1, 3) - cam.pos) @ cam.mat  # [P, 3] camera frame
    d = -p[:, 2]
    f = cam.focal
    safe = np.where(np.abs(d) > 1e-9, d, 1e-9)
    u = cam.width / 2 + f * p[:, 0] / safe - 0.5
    v = cam.height / 2 - f * p[:, 1] / safe - 0.5
    return np.stack([u, v], -1), d


def unproject(cam: Camera, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Pixels [P, 2] with depths [P] (metres from the camera plane) -> world points [P, 3]."""
    uv = np.asarray(uv, float).reshape(-1, 2)
    d = np.asarray(depth, float).reshape(-1)
    f = cam.focal
    x = (uv[:, 0] + 0.5 - cam.width / 2) * d / f
    y = -(uv[:, 1] + 0.5 - cam.height / 2) * d / f
    pc = np.stack([x, y, -d], -1)  # [P, 3]
    return pc @ cam.mat.T + cam.pos


def _pixel(cam: Camera, uv) -> tuple[int, int]:
    u, v = (int(round(float(c))) for c in np.asarray(uv, float).reshape(2))
    if not (0 <= u < cam.width and 0 <= v < cam.height):
        raise RenderError(f"pixel ({u}, {v}) is outside the {cam.width}x{cam.height} image")
    return u, v


def surface_normal(cam: Camera, depth: np.ndarray, uv, seg: np.ndarray | None = None, *, window: int = 3,
                   max_jump: float = 0.01) -> np.ndarray:
    """Unit outward normal [3] at pixel ``uv`` of the depth image [H, W] (plane fit over a window)."""
    u, v = _pixel(cam, uv)
    h, w = depth.shape
    v0, v1, u0, u1 = max(v - window, 0), min(v + window + 1, h), max(u - window, 0), min(u + window + 1, w)
    vv, uu = np.mgrid[v0:v1, u0:u1]
    d = depth[v0:v1, u0:u1]
    keep = np.abs(d - depth[v, u]) < max_jump
    if seg is not None:
        keep &= seg[v0:v1, u0:u1] == seg[v, u]
    if keep.sum() < 3:
        raise RenderError(f"too few surface pixels around ({u}, {v}) to fit a normal")
    pts = unproject(cam, np.stack([uu[keep], vv[keep]], -1), d[keep])  # [K, 3]
    c = pts - pts.mean(0)
    _, s, vt = np.linalg.svd(c, full_matrices=False)
    if s[1] < 1e-6:
        raise RenderError(f"degenerate surface patch around ({u}, {v})")
    n = vt[-1]
    to_cam = cam.pos - pts.mean(0)
    return n if n @ to_cam > 0 else -n


@dataclass(frozen=True)
class SurfacePoint:
    """An unprojected pixel: the 3D point, the outward normal and what was hit."""

    point: np.ndarray  # [3]
    normal: np.ndarray  # [3] outward, unit
    geom: int
    """Geom id under the pixel (-1: background)."""
    uv: tuple[int, int]

    @property
    def direction(self) -> np.ndarray:
        """CoDex's actuation direction ``d = -normal`` [3]."""
        return -self.normal


def surface_point(cam: Camera, depth: np.ndarray, seg: np.ndarray, uv, *, window: int = 3) -> SurfacePoint:
    """Unproject pixel ``uv`` onto the rendered surface: point, outward normal, geom id."""
    u, v = _pixel(cam, uv)
    p = unproject(cam, np.array([[u, v]], float), depth[v, u : u + 1])[0]
    n = surface_normal(cam, depth, (u, v), seg, window=window)
    return SurfacePoint(p, n, int(seg[v, u]), (u, v))


def ray_point(model: mujoco.MjModel, data: mujoco.MjData, cam: Camera, uv, *, static: bool = False
              ) -> SurfacePoint | None:
    """Cast the ray of pixel ``uv`` into the model (``static=False`` skips static geoms such as the table):
    the first surface hit with its normal (``mj_ray``), or None when the ray hits nothing."""
    u, v = _pixel(cam, uv)
    far = unproject(cam, np.array([[u, v]], float), np.array([1.0]))[0]
    vec = far - cam.pos
    vec /= np.linalg.norm(vec)
    gid = np.full((1, 1), -1, dtype=np.int32)
    nrm = np.zeros(3)
    dist = mujoco.mj_ray(model, data, cam.pos.astype(np.float64), vec, None, int(static), -1, gid, nrm)
    if dist < 0:
        return None
    n = nrm if nrm @ vec < 0 else -nrm
    return SurfacePoint(cam.pos + dist * vec, n / max(np.linalg.norm(n), 1e-12), int(gid[0, 0]), (u, v))


__all__ = ["Camera", "ray_point", "SurfacePoint", "camera_at", "project", "surface_normal", "surface_point", "unproject"]
