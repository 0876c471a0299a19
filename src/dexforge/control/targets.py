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
``inside``
    For a drawer: its slide joint name (or ``true``): the anchor is over the middle of the part's stretch
    outside the carcass (where an object can be dropped in), computed as if the drawer were open ``open_q``
    (joint units) when it is open less; ``anchor`` sets the height over the whole object (default ``top``).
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
``pitch``
    Rotation (rad) that tips a horizontal palm normal down toward the table (positive: the palm looks down
    more; about the horizontal axis ``up x normal``), applied after ``yaw``. ``yaw`` and ``pitch`` are the
    members of :data:`POSE_FAMILY` that the generator's feasibility check writes into a stage target when the
    plain approach frame has no collision-free IK solution.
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
FRONT_BOARD_M = 0.015
"""Thickness (m) of a drawer's front board, inside which :func:`_inside_anchor` puts its point (the generated
drawer's board)."""
POSE_FAMILY: tuple[tuple[float, float], ...] = (
    (0.0, 0.0), (0.0, 0.35), (0.0, 0.7), (np.pi / 2, 0.0), (-np.pi / 2, 0.0), (np.pi / 2, 0.35),
    (-np.pi / 2, 0.35), (0.0, 1.05), (np.pi, 0.0), (np.pi, 0.35),
)
"""(yaw, pitch) palm variants (rad) tried in this order when a stage's palm pose has no collision-free IK
solution: the plain frame, pitched down 20 / 40 deg, rolled a quarter turn either way about the palm normal
(plain and pitched 20 deg), pitched down 60 deg, a half turn. Measured on ``franka_leap`` (LEAP hand on the
Franka wrist): a horizontal palm normal 0.3 m from the base has IK only pitched down 40 deg; from 0.4 m the
plain frame works at 0.10-0.32 m height (``docs/actions.md``)."""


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
    if target.get("inside") not in (None, False):
        return _inside_anchor(built, data, target, obj, name), f"{name}.inside[{target['inside']}]"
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


def _inside_anchor(built, data: mujoco.MjData, target: Mapping[str, Any], obj, name: str) -> np.ndarray:
    """Point over the open part of a drawer (``inside``: its slide joint): horizontally the middle of the part's
    stretch outside the carcass, as if open ``open_q`` (joint units) when it is open less; height from
    ``anchor`` over the whole object (``top``: its top face, so a carried object clears the carcass)."""
    model = built.model
    j = target["inside"]
    slides = [jl for jl in obj.joints.values()
              if model.jnt_type[np.flatnonzero(model.jnt_qposadr == jl.qpos_adr)[0]] == mujoco.mjtJoint.mjJNT_SLIDE]
    joint = slides[0] if (j is True and slides) else obj.joints.get(str(j))
    if joint is None or joint not in slides:
        known = ", ".join(jl.name for jl in slides) or "none"
        raise ConfigError(f"object '{name}' has no slide joint '{j}' to put something inside (slide joints: {known})",
                          "target.inside")
    jid = int(np.flatnonzero(model.jnt_qposadr == joint.qpos_adr)[0])
    axis = data.xaxis[jid].copy()
    axis[2] = 0.0
    if np.linalg.norm(axis) < 1e-6:
        raise ConfigError(f"joint '{joint.name}' of '{name}' does not slide horizontally", "target.inside")
    axis /= np.linalg.norm(axis)
    lo, hi = (float(v) for v in joint.range)
    opening = axis if hi > lo else -axis  # world direction the part moves while it opens
    q = float(data.qpos[joint.qpos_adr])
    q_use = max(q, float(target.get("open_q", q))) if hi > lo else min(q, float(target.get("open_q", q)))
    shift = abs(q_use - q)  # metres the part still has to come out
    part = int(model.jnt_bodyid[jid])
    body_of = model.geom_bodyid
    handle = joint.handle_body_id
    geoms = np.flatnonzero((body_of == part) | ((model.body_parentid[body_of] == part) & (body_of != handle)))
    geoms = geoms[body_of[geoms] != (handle if handle is not None else -1)]
    front = max(_support(model, data, g, opening) for g in geoms) + shift  # the part's front face along `opening`
    out_len = abs(q_use - lo)  # the stretch of the part outside the carcass
    lo_b, hi_b = geoms_aabb(model, data, geoms)
    centre = (lo_b + hi_b) / 2 + shift * opening
    along = front - FRONT_BOARD_M - 0.5 * max(out_len - FRONT_BOARD_M, 0.0)
    point = centre + (along - centre @ opening) * opening
    olo, ohi = geoms_aabb(model, data, obj.geom_ids)
    anchor = str(target.get("anchor", "top"))
    point[2] = {"top": ohi[2], "center": 0.5 * (olo[2] + ohi[2])}.get(anchor, lo_b[2])
    return point


def _support(model: mujoco.MjModel, data: mujoco.MjData, g: int, n: np.ndarray) -> float:
    """Largest projection on the unit direction ``n`` [3] of geom ``g``'s bounding box corners (world)."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
    world = (c + signs * h) @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
    return float((world @ n).max())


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
    rot = pose_variant(approach_frame(normal, x_ref), float(target.get("yaw", 0.0)), float(target.get("pitch", 0.0)))
    return pos, quat_from_mat(rot)


def pose_variant(rot: np.ndarray, yaw: float = 0.0, pitch: float = 0.0) -> np.ndarray:
    """Palm frame [3, 3] turned ``yaw`` rad about its own normal (z column), then tipped ``pitch`` rad about the
    world-horizontal axis ``up x normal`` (a horizontal normal tips toward -z; for a vertical normal the palm y
    axis is used)."""
    rot = np.asarray(rot, dtype=float)
    if yaw:
        c, s = np.cos(yaw), np.sin(yaw)
        rot = rot @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    if pitch:
        k = np.cross([0.0, 0.0, 1.0], rot[:, 2])
        k = rot[:, 1] if np.linalg.norm(k) < 1e-6 else k / np.linalg.norm(k)
        kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        rot = (np.eye(3) + np.sin(pitch) * kx + (1 - np.cos(pitch)) * kx @ kx) @ rot  # Rodrigues, world frame
    return rot
