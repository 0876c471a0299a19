"""Measurements of a built scene: world AABBs, contact owners, tilt, robot keep-out boxes."""

from __future__ import annotations

import math

import mujoco
import numpy as np


def collision_geoms(model: mujoco.MjModel, geom_ids: np.ndarray) -> np.ndarray:
    """The subset of ``geom_ids`` that can collide (falls back to all when none can)."""
    g = np.asarray(geom_ids, dtype=np.int64)
    col = g[(model.geom_contype[g] != 0) | (model.geom_conaffinity[g] != 0)] if g.size else g
    return col if col.size else g


def geoms_aabb(model: mujoco.MjModel, data: mujoco.MjData, geom_ids: np.ndarray) -> np.ndarray:
    """World axis-aligned box [6] = (min xyz, max xyz) over geoms (their local AABBs, rotated)."""
    g = np.asarray(geom_ids, dtype=np.int64)
    if g.size == 0:
        return np.full(6, np.nan)
    local = model.geom_aabb[g]  # [G, 6]: centre (3), half extents (3) in the geom frame
    xmat = data.geom_xmat[g].reshape(-1, 3, 3)  # [G, 3, 3]
    centre = data.geom_xpos[g] + np.einsum("gij,gj->gi", xmat, local[:, :3])  # [G, 3]
    half = np.einsum("gij,gj->gi", np.abs(xmat), local[:, 3:])  # [G, 3]
    # planes/huge geoms report enormous extents; clip them so one does not poison the union
    half = np.minimum(half, 5.0)
    return np.concatenate([(centre - half).min(0), (centre + half).max(0)])


def tilt_deg(xmat: np.ndarray) -> float:
    """Angle between a body's z axis and world +z (degrees). xmat: [9] or [3, 3]."""
    z = np.asarray(xmat, dtype=float).reshape(3, 3)[:, 2]
    return math.degrees(math.acos(float(np.clip(z[2], -1.0, 1.0))))


def body_z_axis(xmat: np.ndarray) -> np.ndarray:
    """[3] the body's z axis in world coordinates."""
    return np.asarray(xmat, dtype=float).reshape(3, 3)[:, 2].copy()


def segment_hits_box(p0: np.ndarray, p1: np.ndarray, box: np.ndarray, shrink: float = 0.01) -> bool:
    """Slab test: does the segment p0->p1 cross the AABB ``box`` [6] (shrunk by ``shrink`` per side)?"""
    lo, hi = box[:3] + shrink, box[3:] - shrink
    if np.any(lo > hi):
        return False
    d = p1 - p0
    t0, t1 = 0.0, 1.0
    for k in range(3):
        if abs(d[k]) < 1e-12:
            if p0[k] < lo[k] or p0[k] > hi[k]:
                return False
            continue
        a, b = (lo[k] - p0[k]) / d[k], (hi[k] - p0[k]) / d[k]
        if a > b:
            a, b = b, a
        t0, t1 = max(t0, a), min(t1, b)
        if t0 > t1:
            return False
    return True


def point_in_box(p: np.ndarray, box: np.ndarray, margin: float = 0.0) -> bool:
    return bool(np.all(p >= box[:3] - margin) and np.all(p <= box[3:] + margin))


def robot_keepout(built, data: mujoco.MjData, below_z: float) -> list[list[float]]:
    """AABBs [6] of robot bodies whose lowest point is under ``below_z`` (what objects must not overlap)."""
    model = built.model
    out = []
    for b in built.robot.body_ids:
        g = np.flatnonzero(model.geom_bodyid == b)
        g = g[(model.geom_contype[g] != 0) | (model.geom_conaffinity[g] != 0)]
        if g.size == 0:
            continue
        box = geoms_aabb(model, data, g)
        if box[2] < below_z:
            out.append([round(float(v), 4) for v in box])
    return out
