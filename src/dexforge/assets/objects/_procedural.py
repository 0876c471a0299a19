"""Shared machinery for procedural objects: register a builder with its real-world size and mass.

A procedural builder draws the object at scale 1 around any origin; :func:`finish` moves the origin to the
bottom centre of the collision geometry, normalises the total mass to the real-world value and applies
``req.scale``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from dexforge.assets.objects import OBJECTS
from dexforge.assets.objects._spec import (
    G,
    exclude_internal,
    geom,
    harden_limits,
    new_spec,
    normalise_mass,
    quat_axis_angle,
    scale_spec,
    spec_bounds,
)
from dexforge.assets.objects.base import BuildRequest, ObjectAsset, ObjectInfo
from dexforge.errors import ConfigError
from dexforge.utils.quat import quat_mul

Drawer = Callable[[mujoco.MjSpec, mujoco.MjsBody, tuple[float, float, float, float]], None]
"""Draws the object into ``root``; the third argument is the main colour (``req.rgba`` or the default)."""


def check_scale(req: BuildRequest) -> float:
    s = float(req.scale)
    if not math.isfinite(s) or s <= 0:
        raise ConfigError(f"must be finite and > 0; got {req.scale}", "scale")
    return s


def recentre(spec: mujoco.MjSpec) -> None:
    """Shift everything under ``root`` so the root origin is the bottom centre of the collision geometry."""
    lo, hi = spec_bounds(spec, collision_only=True)
    shift = -np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])  # [3]
    root = spec.body("root")
    for el in [*root.geoms, *root.sites, *root.bodies, *root.frames, *root.cameras, *root.lights, *root.joints]:
        if getattr(el, "frame", None) is not None:
            continue  # placed relative to a frame that is itself shifted
        el.pos = (np.asarray(el.pos) + shift).tolist()


def finish(spec: mujoco.MjSpec, mass: float, scale: float, *, recentre_origin: bool = True) -> mujoco.MjSpec:
    if recentre_origin:
        recentre(spec)
    normalise_mass(spec, mass)
    exclude_internal(spec)
    harden_limits(spec)
    return scale_spec(spec, scale)


def scaled_info(info: ObjectInfo, req: BuildRequest) -> ObjectInfo:
    s = check_scale(req)
    if s == 1.0:
        return info
    return dataclasses.replace(info, size=tuple(float(v) * s for v in info.size), mass=info.mass * s**3)


def register_procedural(info: ObjectInfo, draw: Drawer, default_rgba: Sequence[float]) -> ObjectAsset:
    """Register ``info.id`` with a builder that draws, recentres, normalises mass and scales."""
    default = tuple(float(c) for c in default_rgba)

    def build(req: BuildRequest) -> mujoco.MjSpec:
        s = check_scale(req)
        spec, root = new_spec(info.id.replace("/", "_"))
        draw(spec, root, tuple(req.rgba) if req.rgba is not None else default)  # type: ignore[arg-type]
        return finish(spec, info.mass, s, recentre_origin=not info.fixed_base)

    asset = ObjectAsset(info=info, build=build, info_for=lambda req: scaled_info(info, req))
    OBJECTS.register(info.id, asset)
    return asset


# --------------------------------------------------------------------------------------- shape helpers


def ring_wall(body: mujoco.MjsBody, profile: Sequence[tuple[float, float]], n: int, thickness: float, *,
              centre: Sequence[float] = (0.0, 0.0), density: float = 1000.0, rgba=None) -> int:
    """Collision wall of a container: ``n`` boxes per profile segment around the z axis.

    ``profile`` lists (outer radius, z) points bottom-up; each box spans one segment, lies on the inner
    side of the outer surface and is tilted to follow the wall slope. Returns the number of geoms added.
    """
    count = 0
    for (r0, z0), (r1, z1) in zip(profile[:-1], profile[1:], strict=True):
        dr, dz = r1 - r0, z1 - z0
        length = math.hypot(dr, dz)
        alpha = math.atan2(dr, dz)  # tilt of the wall from vertical, outward positive
        rm = (r0 + r1) / 2 - thickness / 2 * math.cos(alpha)
        zm = (z0 + z1) / 2 + thickness / 2 * math.sin(alpha)
        half_w = math.pi * max(r0, r1) / n * 1.08
        for k in range(n):
            th = 2 * math.pi * k / n
            qz = quat_axis_angle((0, 0, 1), th)
            qy = quat_axis_angle((0, 1, 0), alpha)
            q = quat_mul(qz, qy).tolist()
            pos = (centre[0] + rm * math.cos(th), centre[1] + rm * math.sin(th), zm)
            geom(body, G.mjGEOM_BOX, (thickness / 2, half_w, length / 2), pos, quat=q, role="collision",
                 density=density, rgba=rgba)
            count += 1
    return count




def segment(body: mujoco.MjsBody, gtype: int, p0: Sequence[float], p1: Sequence[float], radius: float,
            **kw) -> mujoco.MjsGeom:
    """A capsule/cylinder between two points (explicit pos/quat/size, no ``fromto``)."""
    from dexforge.assets.objects._spec import quat_z_to

    a, b = np.asarray(p0, float), np.asarray(p1, float)
    d = b - a
    half = float(np.linalg.norm(d)) / 2
    return geom(body, gtype, (radius, half), ((a + b) / 2).tolist(), quat=quat_z_to(d), **kw)
