"""Primitive shapes ``primitive/box|sphere|cylinder|capsule`` parameterised by ``size``."""

from __future__ import annotations

import mujoco
import numpy as np

from dexforge.assets.objects import OBJECTS
from dexforge.assets.objects.base import BuildRequest, ObjectAsset, ObjectInfo
from dexforge.errors import ConfigError

DENSITY = 500.0  # kg/m^3, light wood/plastic

# name -> (number of size values, meaning, default size)
_SHAPES = {
    "box": (3, "full extents x, y, z (m)", (0.05, 0.05, 0.05)),
    "sphere": (1, "radius (m)", (0.03,)),
    "cylinder": (2, "radius, height (m)", (0.03, 0.1)),
    "capsule": (2, "radius, cylinder-part height (m)", (0.02, 0.08)),
}


def _dims(shape: str, req: BuildRequest) -> tuple[float, ...]:
    n, meaning, default = _SHAPES[shape]
    size = tuple(req.size) if req.size is not None else default
    if len(size) != n:
        raise ConfigError(f"primitive/{shape} needs {n} value(s): {meaning}; got {list(size)}", "size")
    if any((not np.isfinite(s)) or s <= 0 for s in size):
        raise ConfigError(f"all values must be finite and > 0; got {list(size)}", "size")
    return tuple(float(s) * req.scale for s in size)


def _extents(shape: str, d: tuple[float, ...]) -> tuple[float, float, float]:
    if shape == "box":
        return d  # type: ignore[return-value]
    if shape == "sphere":
        return (2 * d[0],) * 3  # type: ignore[return-value]
    if shape == "cylinder":
        return (2 * d[0], 2 * d[0], d[1])
    return (2 * d[0], 2 * d[0], d[1] + 2 * d[0])


def _volume(shape: str, d: tuple[float, ...]) -> float:
    if shape == "box":
        return d[0] * d[1] * d[2]
    if shape == "sphere":
        return 4 / 3 * np.pi * d[0] ** 3
    if shape == "cylinder":
        return np.pi * d[0] ** 2 * d[1]
    return np.pi * d[0] ** 2 * d[1] + 4 / 3 * np.pi * d[0] ** 3


def _make(shape: str):
    def info_for(req: BuildRequest) -> ObjectInfo:
        d = _dims(shape, req)
        ext = _extents(shape, d)
        return ObjectInfo(
            id=f"primitive/{shape}",
            kind="primitive",
            category="primitive",
            size=ext,
            mass=float(DENSITY * _volume(shape, d)),
            graspable=max(ext[:2]) <= 0.12,
            description=f"a {shape} primitive; size = {_SHAPES[shape][1]}",
            tags=("grasp", "lift", "push", "place", "stack") if shape == "box" else ("grasp", "lift", "push", "place"),
        )

    def build(req: BuildRequest) -> mujoco.MjSpec:
        d = _dims(shape, req)
        ext = _extents(shape, d)
        spec = mujoco.MjSpec()
        body = spec.worldbody.add_body(name="root")
        geom = body.add_geom(name="geom")
        rgba = req.rgba or (0.85, 0.35, 0.2, 1.0)
        geom.rgba = list(rgba)
        geom.density = DENSITY
        half_h = ext[2] / 2
        if shape == "box":
            geom.type = mujoco.mjtGeom.mjGEOM_BOX
            geom.size = [d[0] / 2, d[1] / 2, d[2] / 2]
        elif shape == "sphere":
            geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
            geom.size = [d[0], 0, 0]
        elif shape == "cylinder":
            geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            geom.size = [d[0], d[1] / 2, 0]
        else:
            geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
            geom.size = [d[0], d[1] / 2, 0]
        geom.pos = [0, 0, half_h]  # origin at the bottom centre
        geom.friction = [1.0, 0.01, 0.001]
        return spec

    default = info_for(BuildRequest())
    return ObjectAsset(info=default, build=build, info_for=info_for)


for _shape in _SHAPES:
    OBJECTS.register(f"primitive/{_shape}", _make(_shape))
