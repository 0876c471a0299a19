"""Resolve a stage's ``target`` dict (:attr:`dexforge.scene.config.StageConfig.target`) into a palm pose.

Schema (every key optional unless noted; unknown keys are ignored so the task layer can add its own):

``object``
    Scene object name. Required unless ``pos`` is given.
``site``
    A functional site of the object (a key of ``BuiltObject.site_ids`` such as ``activation``) or a full
    model site name; the anchor becomes that site's position.
``handle``
    For articulated objects: an internal joint name (or ``true`` for the first joint with a handle); the
    anchor becomes the centre of that joint's handle body.
``anchor``
    Point of the object used when neither ``site`` nor ``handle`` is given: ``center`` (default, centre of
    the world-aligned bounding box of the object's geoms), ``top`` (centre of the box's top face) or
    ``origin`` (the object's root body origin, the bottom centre for resting objects).
``pos``
    Absolute world position [3] (m) instead of an object anchor.
``offset``
    World-frame offset [3] (m) added to the anchor, e.g. ``[0, 0, 0.12]`` = 12 cm above.
``approach``
    ``top`` (palm z axis points straight down into the object), ``side`` (horizontal, perpendicular to the
    robot→object direction, the hand coming from the robot's centre line), or ``front`` (horizontal,
    along the robot→object direction: the hand comes from the robot side). Default ``top``.
``approach_dir``
    Explicit palm-normal direction [3] (world), overriding ``approach``.
``yaw``
    Rotation (rad) of the palm about its normal, applied after the approach frame is built.
``quat``
    Explicit palm orientation [w, x, y, z], overriding ``approach``/``approach_dir``/``yaw``.

The palm frame is the robot's palm site (z axis out of the palm). Besides its z axis, the approach frame
fixes the palm x axis: for ``top`` it is the horizontal robot→object direction, for ``side``/``front``
it is world +z (projected to be orthogonal to the palm normal).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np

from dexforge.errors import ConfigError
from dexforge.utils.quat import quat_from_mat

APPROACHES = ("top", "side", "front")
ANCHORS = ("center", "top", "origin")


def _vec(target: Mapping[str, Any], key: str, n: int) -> np.ndarray:
    try:
        v = np.asarray(target[key], dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"must be a list of {n} numbers", f"target.{key}") from None
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ConfigError(f"must be a list of {n} finite numbers, got {target[key]!r}", f"target.{key}")
    return v


def geoms_aabb(model: mujoco.MjModel, data: mujoco.MjData, geom_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World-aligned bounding box (lo [3], hi [3]) of the given geoms at the current kinematics."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)  # [8, 3]
    for g in np.asarray(geom_ids, dtype=int):
        c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        corners = c + signs * h  # [8, 3] in the geom frame
        world = corners @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]  # [8, 3]
        lo = np.minimum(lo, world.min(axis=0))
        hi = np.maximum(hi, world.max(axis=0))
    return lo, hi


def _anchor(built, data: mujoco.MjData, target: Mapping[str, Any]) -> tuple[np.ndarray, str]:
    """World position [3] of the target's anchor point and a short description."""
    model = built.model
    if "object" not in target:
        if "pos" in target:
            return _vec(target, "pos", 3), "pos"
        raise ConfigError("a motion-planning target needs 'object' (a scene object name) or 'pos'", "target")
    name = str(target["object"])
    if name not in built.objects:
        raise ConfigError(f"unknown object '{name}' (objects: {', '.join(built.objects) or 'none'})", "target.object")
    obj = built.objects[name]
    if target.get("site") is not None:
        key = str(target["site"])
        sid = obj.site_ids.get(key)
        if sid is None:
            sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, key)
            if sid < 0:
                sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{name}/{key}")
        if sid is None or sid < 0:
            known = ", ".join(obj.site_ids) or "none"
            raise ConfigError(f"object '{name}' has no site '{key}' (functional sites: {known})", "target.site")
        return data.site_xpos[sid].copy(), f"{name}.site[{key}]"
    if target.get("handle") not in (None, False):
        h = target["handle"]
        with_handle = [j for j in obj.joints.values() if j.handle_body_id is not None]
        if h is True:
            if not with_handle:
                raise ConfigError(f"object '{name}' has no joint with a handle", "target.handle")
            joint = with_handle[0]
        else:
            joint = obj.joints.get(str(h))
            if joint is None or joint.handle_body_id is None:
                known = ", ".join(j.name for j in with_handle) or "none"
                raise ConfigError(f"object '{name}' has no handle joint '{h}' (joints with handles: {known})",
                                  "target.handle")
        body = joint.handle_body_id
        geoms = np.flatnonzero(model.geom_bodyid == body)
        if geoms.size:
            lo, hi = geoms_aabb(model, data, geoms)
            return (lo + hi) / 2, f"{name}.handle[{joint.name}]"
        return data.xpos[body].copy(), f"{name}.handle[{joint.name}]"
    anchor = str(target.get("anchor", "center"))
    if anchor not in ANCHORS:
        raise ConfigError(f"unknown anchor '{anchor}' (use one of {', '.join(ANCHORS)})", "target.anchor")
    if anchor == "origin" or obj.geom_ids.size == 0:
        return data.xpos[obj.body_id].copy(), name
    lo, hi = geoms_aabb(model, data, obj.geom_ids)
    centre = (lo + hi) / 2
    if anchor == "top":
        centre[2] = hi[2]
    return centre, f"{name}.{anchor}"


def approach_frame(normal: np.ndarray, x_ref: np.ndarray) -> np.ndarray:
    """Rotation [3, 3] whose z column is ``normal`` and whose x column is ``x_ref`` made orthogonal to it."""
    z = np.asarray(normal, dtype=float)
    z = z / np.linalg.norm(z)
    x = np.asarray(x_ref, dtype=float) - (np.asarray(x_ref, dtype=float) @ z) * z
    if np.linalg.norm(x) < 1e-6:  # reference parallel to the normal: pick any orthogonal axis
        alt = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = alt - (alt @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def resolve_target_pose(built, data: mujoco.MjData, target: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Palm target (pos [3], quat [4] wxyz) in the world frame for a stage ``target`` dict.

    ``data`` must hold current kinematics (call ``mj_forward`` / ``mj_kinematics`` first). Raises
    :class:`~dexforge.errors.ConfigError` naming the offending key (``target.object``...).
    """
    if not isinstance(target, Mapping):
        raise ConfigError(f"must be a mapping, got {type(target).__name__}", "target")
    anchor, _ = _anchor(built, data, target)
    pos = anchor + (_vec(target, "offset", 3) if "offset" in target else 0.0)
    if "quat" in target:
        q = _vec(target, "quat", 4)
        n = np.linalg.norm(q)
        if n < 1e-9:
            raise ConfigError("quaternion must be non-zero ([w, x, y, z])", "target.quat")
        return pos, q / n
    base = data.xpos[built.robot.body_ids[0]] if built.robot.body_ids.size else np.zeros(3)
    d = anchor - base
    d[2] = 0.0
    fwd = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-6 else np.array([1.0, 0.0, 0.0])  # robot→object, horizontal
    up = np.array([0.0, 0.0, 1.0])
    if "approach_dir" in target:
        normal = _vec(target, "approach_dir", 3)
        if np.linalg.norm(normal) < 1e-9:
            raise ConfigError("must be a non-zero direction", "target.approach_dir")
        normal = normal / np.linalg.norm(normal)
        x_ref = fwd if abs(normal @ up) > 0.7 else up
    else:
        approach = str(target.get("approach", "top"))
        if approach not in APPROACHES:
            raise ConfigError(f"unknown approach '{approach}' (use one of {', '.join(APPROACHES)})", "target.approach")
        if approach == "top":
            normal, x_ref = -up, fwd
        elif approach == "front":
            normal, x_ref = fwd, up
        else:
            left = np.cross(up, fwd)  # horizontal, perpendicular to fwd
            side = 1.0 if (anchor[1] - base[1]) >= 0 else -1.0
            normal, x_ref = side * left, up  # object left of the robot: palm comes from its right, facing +left
    rot = approach_frame(normal, x_ref)
    yaw = float(target.get("yaw", 0.0))
    if yaw:
        c, s = np.cos(yaw), np.sin(yaw)
        rot = rot @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return pos, quat_from_mat(rot)
