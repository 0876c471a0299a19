"""Keypoint proposal: points fixed to objects, chosen from their geometry, independent of the instruction.

* Manipulable objects: the extremities along the principal axes of their collision geometry about its
  centre (``centre ± axis * extent``: for a box, the six face centres).
* Static objects (fixed objects, furniture, the table, and any object the caller marks static): points
  spread uniformly over their upward-facing surfaces (k-means centres of a grid on every face whose normal
  points up, each snapped to its nearest grid point).
* Keypoints whose projections into the overlay image fall outside it, or closer than ``min_pixels`` to an
  earlier kept keypoint, are dropped; the rest are numbered 1..K.

Each keypoint is stored in the frame of its object's root body, so :mod:`dexforge.keypoints.tracking` can
follow it through the simulation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from dexforge.keypoints.camera import project

TABLE = "table"
"""Name under which the table's keypoints appear (it is not a scene object)."""


@dataclass(frozen=True)
class ProposalConfig:
    """Keypoint proposal settings."""

    static_keypoints: int = 4
    """Keypoints per static object (k-means centres over its upward surfaces)."""
    table_keypoints: int = 6
    """Keypoints on the table (its visible part inside ``table_region``)."""
    table_region: tuple[float, float, float, float] = (-0.2, 0.45, -0.45, 0.45)
    """x_min, x_max, y_min, y_max (m) of the table area that gets keypoints (the robot's workspace)."""
    grid: float = 0.02
    """Grid spacing on upward surfaces (m)."""
    up_cos: float = 0.9
    """A face is upward when its normal's z component is at least this."""
    min_pixels: float = 10.0
    """Keypoints closer than this in the overlay image to an earlier kept one are dropped (px)."""


@dataclass
class KeypointSet:
    """K keypoints, each attached to one object's root body."""

    ids: list[str]
    """Keypoint ids "1".."K" (what the model sees)."""
    objects: list[str]
    """Object name of each keypoint (``table`` for the table)."""
    local: np.ndarray  # [K, 3]
    """Position in the object's root-body frame (world frame for the table)."""
    static: dict[str, bool] = field(default_factory=dict)
    """Object name -> True for static objects (their keypoints sit on upward surfaces)."""

    def __len__(self) -> int:
        return len(self.ids)

    def of(self, obj: str) -> list[str]:
        """Ids of the keypoints on ``obj``."""
        return [i for i, o in zip(self.ids, self.objects, strict=True) if o == obj]

    def index(self, ids) -> np.ndarray:
        """Row indices [k] of keypoint ids."""
        pos = {k: n for n, k in enumerate(self.ids)}
        return np.asarray([pos[str(i)] for i in ids], dtype=np.int64)

    def to_dict(self) -> dict:
        return {"ids": list(self.ids), "objects": list(self.objects), "local": self.local.tolist(),
                "static": dict(self.static)}


def _box_faces(half: np.ndarray):
    """(centre, normal, in-plane axes u, v with half-lengths) of the six faces of a box, geom frame."""
    for ax in range(3):
        for s in (-1.0, 1.0):
            n = np.zeros(3)
            n[ax] = s
            u, v = [a for a in range(3) if a != ax]
            yield n * half[ax], n, (u, half[u]), (v, half[v])


def _surface_points(model: mujoco.MjModel, data: mujoco.MjData, g: int, step: float) -> tuple[np.ndarray, np.ndarray]:
    """World points [P, 3] on geom ``g``'s surface and their outward normals [P, 3]."""
    G = mujoco.mjtGeom
    t = int(model.geom_type[g])
    pos, rot = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)
    size = model.geom_size[g]
    pts, nrm = [], []
    if t == G.mjGEOM_BOX:
        for c, n, (u, hu), (v, hv) in _box_faces(size):
            nu, nv = max(2, int(2 * hu / step) + 1), max(2, int(2 * hv / step) + 1)
            a, b = np.meshgrid(np.linspace(-hu, hu, nu), np.linspace(-hv, hv, nv))
            p = np.repeat(c[None], a.size, 0)
            p[:, u] += a.ravel()
            p[:, v] += b.ravel()
            pts.append(p)
            nrm.append(np.repeat(n[None], a.size, 0))
    elif t == G.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        a, n = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
        v = model.mesh_vert[a : a + n].astype(float)
        pts.append(v)
        nrm.append(v - v.mean(0))
    else:  # sphere, capsule, cylinder, ellipsoid: a ring-and-cap sample
        r = float(size[0])
        h = float(size[1]) if t in (G.mjGEOM_CAPSULE, G.mjGEOM_CYLINDER) else 0.0
        th = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        for z in np.linspace(-h, h, max(2, int(2 * h / step) + 1)) if h > 0 else [0.0]:
            pts.append(np.stack([r * np.cos(th), r * np.sin(th), np.full_like(th, z)], 1))
            nrm.append(np.stack([np.cos(th), np.sin(th), np.zeros_like(th)], 1))
        cap = h + (r if t != G.mjGEOM_CYLINDER else 0.0)
        pts.append(np.array([[0, 0, cap], [0, 0, -cap]]))
        nrm.append(np.array([[0, 0, 1.0], [0, 0, -1.0]]))
    p = np.concatenate(pts)
    n = np.concatenate(nrm)
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-9)
    return p @ rot.T + pos, n @ rot.T


def _collision_geoms(model: mujoco.MjModel, geoms: np.ndarray) -> np.ndarray:
    g = np.asarray(geoms, dtype=np.int64)
    return g[(model.geom_contype[g] != 0) | (model.geom_conaffinity[g] != 0)]


def extremity_keypoints(points: np.ndarray) -> np.ndarray:
    """Six points [6, 3]: ``centre ± axis * extent`` along the principal axes of ``points`` [P, 3], where
    the centre is the middle of the points' extent in the principal frame (order: major -, major +, ...)."""
    mu = points.mean(0)
    _, _, vt = np.linalg.svd(points - mu, full_matrices=False)
    axes = vt  # rows: principal axes, major first
    proj = (points - mu) @ axes.T  # [P, 3]
    lo, hi = proj.min(0), proj.max(0)
    centre = mu + ((lo + hi) / 2) @ axes
    half = (hi - lo) / 2
    out = []
    for a in range(3):
        for s in (-1.0, 1.0):
            out.append(centre + s * half[a] * axes[a])
    return np.asarray(out)


def _kmeans_spread(points: np.ndarray, k: int, iters: int = 12) -> np.ndarray:
    """k points spread uniformly over ``points`` [P, 3]: Lloyd's k-means from a farthest-point start,
    each centre snapped to its nearest sample (so it lies on the surface)."""
    if len(points) <= k:
        return points.copy()
    idx = [int(np.argmin(np.linalg.norm(points - points.mean(0), axis=1)))]
    d = np.linalg.norm(points - points[idx[0]], axis=1)
    for _ in range(k - 1):
        idx.append(int(np.argmax(d)))
        d = np.minimum(d, np.linalg.norm(points - points[idx[-1]], axis=1))
    c = points[idx].copy()
    for _ in range(iters):
        lab = np.argmin(np.linalg.norm(points[:, None] - c[None], axis=2), axis=1)
        for j in range(k):
            if np.any(lab == j):
                c[j] = points[lab == j].mean(0)
    snap = np.argmin(np.linalg.norm(points[:, None] - c[None], axis=2), axis=0)
    return points[np.unique(snap)]


def upward_points(model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray, cfg: ProposalConfig) -> np.ndarray:
    """Grid points [P, 3] on the upward faces of ``geoms`` that no other of those geoms covers."""
    pts = []
    for g in _collision_geoms(model, geoms):
        p, n = _surface_points(model, data, int(g), cfg.grid)
        pts.append(p[n[:, 2] >= cfg.up_cos])
    if not pts:
        return np.zeros((0, 3))
    p = np.concatenate(pts)
    if not len(p):
        return p
    # drop points that lie inside another geom of the set (covered faces, e.g. leg tops under a board)
    keep = np.ones(len(p), dtype=bool)
    for g in _collision_geoms(model, geoms):
        if int(model.geom_type[g]) != int(mujoco.mjtGeom.mjGEOM_BOX):
            continue
        local = (p + np.array([0, 0, 0.003]) - data.geom_xpos[g]) @ data.geom_xmat[g].reshape(3, 3)
        keep &= ~np.all(np.abs(local) < model.geom_size[g] - 1e-6, axis=1)
    return p[keep]


def _object_is_static(built, name: str) -> bool:
    o = built.objects[name]
    return bool(o.free_qpos_adr is None or o.info.fixed_base or o.info.category == "furniture")


def propose_keypoints(built, data: mujoco.MjData, camera: str, width: int, height: int,
                      cfg: ProposalConfig | None = None, *, static: set[str] | None = None,
                      include_table: bool = True) -> KeypointSet:
    """Keypoints of every object of ``built`` (a :class:`~dexforge.scene.builder.BuiltScene`) at ``data``.

    ``static``: extra object names treated as fixtures (e.g. a box used as a stand).
    """
    cfg = cfg or ProposalConfig()
    model = built.model
    world, owner, is_static = [], [], {}
    for name, o in built.objects.items():
        st = _object_is_static(built, name) or (static is not None and name in static)
        is_static[name] = st
        geoms = _collision_geoms(model, o.geom_ids)
        if st:
            kp = _kmeans_spread(upward_points(model, data, geoms, cfg), cfg.static_keypoints)
        else:
            pts = np.concatenate([_surface_points(model, data, int(g), cfg.grid)[0] for g in geoms])
            kp = extremity_keypoints(pts)
        world.append(kp)
        owner += [name] * len(kp)
    if include_table and built.table_geom_id is not None:
        x0, x1, y0, y1 = cfg.table_region
        tg = built.table_geom_id
        p = upward_points(model, data, np.array([tg]), cfg)
        p = p[(p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)]
        kp = _kmeans_spread(p, cfg.table_keypoints)
        world.append(kp)
        owner += [TABLE] * len(kp)
        is_static[TABLE] = True
    pts = np.concatenate(world) if world else np.zeros((0, 3))
    uv, vis = project(model, data, camera, pts, width, height)
    keep = []
    for i in range(len(pts)):
        if not vis[i]:
            continue
        if keep and np.min(np.linalg.norm(uv[keep] - uv[i], axis=1)) < cfg.min_pixels:
            continue
        keep.append(i)
    pts = pts[keep]
    owner = [owner[i] for i in keep]
    local = np.zeros_like(pts)
    for n, (p, name) in enumerate(zip(pts, owner, strict=True)):
        if name == TABLE:
            local[n] = p
        else:
            b = built.objects[name].body_id
            local[n] = (p - data.xpos[b]) @ data.xmat[b].reshape(3, 3)
    return KeypointSet(ids=[str(i + 1) for i in range(len(pts))], objects=owner, local=local, static=is_static)
