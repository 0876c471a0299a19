"""Small MjSpec helpers shared by the object builders: geoms, materials, scaling, bounds, mass.

Conventions used by every procedural object:

* collision geoms live in group 3 (``contype = conaffinity = 1``) and carry the mass;
* visual-only geoms (meshes, stickers, labels) live in group 2 with ``contype = conaffinity = 0`` and
  zero density, so they never touch anything and never change the mass;
* a geom that is both (a sphere that looks like a tennis ball) lives in group 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

G = mujoco.mjtGeom
GRASP_FRICTION = (1.0, 0.005, 0.0001)
"""Sliding, torsional, rolling friction for graspable objects (rubber-on-plastic-like)."""

COLLISION_GROUP = 3
VISUAL_GROUP = 2


def new_spec(model_name: str) -> tuple[mujoco.MjSpec, mujoco.MjsBody]:
    """A fresh spec with the single ``root`` body every object builder must return."""
    spec = mujoco.MjSpec()
    spec.modelname = model_name
    spec.compiler.degree = False  # joint ranges in rad; every element keeps its own spec's compiler on attach
    root = spec.worldbody.add_body(name="root")
    return spec, root


def material(spec: mujoco.MjSpec, name: str, rgba: Sequence[float], *, specular: float = 0.3,
             shininess: float = 0.3, reflectance: float = 0.0) -> str:
    """Add (once) a plain-colour material and return its name."""
    if spec.material(name) is None:
        spec.add_material(name=name, rgba=list(rgba), specular=specular, shininess=shininess,
                          reflectance=reflectance)
    return name


def quat_z_to(direction: Sequence[float]) -> list[float]:
    """Quaternion [w, x, y, z] rotating the +z axis onto ``direction``."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ d)
    if c > 1 - 1e-12:
        return [1.0, 0.0, 0.0, 0.0]
    if c < -1 + 1e-12:
        return [0.0, 1.0, 0.0, 0.0]
    axis = np.cross(z, d)
    axis /= np.linalg.norm(axis)
    half = math.acos(c) / 2
    return [math.cos(half), *(math.sin(half) * axis).tolist()]


def quat_axis_angle(axis: Sequence[float], angle: float) -> list[float]:
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    return [math.cos(angle / 2), *(math.sin(angle / 2) * a).tolist()]


def geom(body: mujoco.MjsBody, gtype: int, size: Sequence[float], pos: Sequence[float] = (0, 0, 0), *,
         quat: Sequence[float] | None = None, rgba: Sequence[float] | None = None, mat: str | None = None,
         role: str = "both", density: float = 1000.0, mass: float | None = None,
         friction: Sequence[float] = GRASP_FRICTION, condim: int = 4, name: str | None = None,
         mesh: str | None = None) -> mujoco.MjsGeom:
    """Add a geom. ``role``: ``collision`` (group 3), ``visual`` (group 2, massless) or ``both`` (group 0)."""
    g = body.add_geom()
    if name:
        g.name = name
    g.type = gtype
    sz = list(size) + [0.0] * (3 - len(size))
    g.size = sz
    g.pos = list(pos)
    if quat is not None:
        g.quat = list(quat)
    if mesh is not None:
        g.meshname = mesh
    if rgba is not None:
        g.rgba = list(rgba)
    if mat is not None:
        g.material = mat
    if role == "visual":
        g.contype = 0
        g.conaffinity = 0
        g.group = VISUAL_GROUP
        g.density = 0.0
        g.mass = 0.0
    else:
        g.group = COLLISION_GROUP if role == "collision" else 0
        g.contype = 1
        g.conaffinity = 1
        g.condim = condim
        g.friction = list(friction)
        if mass is not None:
            g.mass = mass
        else:
            g.density = density
        if role == "collision":
            g.rgba = [0.5, 0.5, 0.9, 0.4] if rgba is None else list(rgba)
    return g


def add_mesh(spec: mujoco.MjSpec, name: str, verts: np.ndarray, faces: np.ndarray) -> str:
    """Register a user mesh (verts [V, 3] float, faces [F, 3] int) and return its name."""
    m = spec.add_mesh(name=name)
    m.uservert = np.asarray(verts, dtype=np.float64).reshape(-1).tolist()
    m.userface = np.asarray(faces, dtype=np.int32).reshape(-1).tolist()
    return name


def site(body: mujoco.MjsBody, name: str, pos: Sequence[float], *, quat: Sequence[float] | None = None,
         size: float = 0.004, rgba: Sequence[float] = (1.0, 0.2, 0.2, 0.8)) -> mujoco.MjsSite:
    s = body.add_site(name=name, pos=list(pos), size=[size, size, size], rgba=list(rgba))
    s.group = 4
    if quat is not None:
        s.quat = list(quat)
    return s


# ----------------------------------------------------------------------------------------------- scaling


def scale_spec(spec: mujoco.MjSpec, s: float) -> mujoco.MjSpec:
    """Uniformly scale every length in ``spec`` by ``s`` in place (masses follow density as s^3).

    Explicit masses scale by s^3 and inertias by s^5; joint stiffness/damping/armature/frictionloss
    scale so that natural frequencies and damping ratios stay the same (hinge s^5, slide s^3).
    """
    if s == 1.0:
        return spec
    s3, s5 = s**3, s**5
    for b in spec.bodies:
        b.pos = (np.asarray(b.pos) * s).tolist()
        b.ipos = (np.asarray(b.ipos) * s).tolist()
        if b.explicitinertial:
            b.mass = b.mass * s3
            b.inertia = (np.asarray(b.inertia) * s5).tolist()
    for f in spec.frames:
        f.pos = (np.asarray(f.pos) * s).tolist()
    for g in spec.geoms:
        g.pos = (np.asarray(g.pos) * s).tolist()
        if g.type != G.mjGEOM_MESH:
            g.size = (np.asarray(g.size) * s).tolist()
        ft = np.asarray(g.fromto)
        if np.all(np.isfinite(ft)) and np.any(ft != 0):
            g.fromto = (ft * s).tolist()
        if not math.isnan(g.mass) and g.mass > 0:
            g.mass = g.mass * s3
    for st in spec.sites:
        st.pos = (np.asarray(st.pos) * s).tolist()
        st.size = (np.asarray(st.size) * s).tolist()
    for j in spec.joints:
        j.pos = (np.asarray(j.pos) * s).tolist()
        k = s5 if j.type == mujoco.mjtJoint.mjJNT_HINGE else s3
        if j.type == mujoco.mjtJoint.mjJNT_SLIDE:
            j.range = (np.asarray(j.range) * s).tolist()
            j.springref = j.springref * s
        j.stiffness = (np.asarray(j.stiffness) * k).tolist() if np.ndim(j.stiffness) else j.stiffness * k
        j.damping = (np.asarray(j.damping) * k).tolist() if np.ndim(j.damping) else j.damping * k
        j.armature = j.armature * k
        j.frictionloss = j.frictionloss * k
    for m in spec.meshes:
        m.scale = (np.asarray(m.scale) * s).tolist()
    for c in spec.cameras:
        c.pos = (np.asarray(c.pos) * s).tolist()
    for li in spec.lights:
        li.pos = (np.asarray(li.pos) * s).tolist()
    return spec


def collision_geom_ids(model: mujoco.MjModel) -> np.ndarray:
    return np.flatnonzero((model.geom_contype != 0) | (model.geom_conaffinity != 0))


def world_aabb(model: mujoco.MjModel, data: mujoco.MjData, geom_ids: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """Exact world-frame axis-aligned bounds (lo [3], hi [3]) of the given geoms (after ``mj_forward``).

    Planes are skipped; meshes use their vertices; primitives use closed-form extents.
    """
    ids = np.arange(model.ngeom) if geom_ids is None else np.asarray(geom_ids)
    los, his = [], []
    for g in ids:
        t = int(model.geom_type[g])
        if t in (int(G.mjGEOM_PLANE), int(G.mjGEOM_HFIELD)):
            continue
        if t == G.mjGEOM_MESH:
            w = _mesh_world_verts(model, data, g)  # [V, 3]
            los.append(w.min(0))
            his.append(w.max(0))
            continue
        R = data.geom_xmat[g].reshape(3, 3)
        c = data.geom_xpos[g]
        sz = model.geom_size[g]
        if t == G.mjGEOM_SPHERE:
            half = np.full(3, sz[0])
        elif t in (int(G.mjGEOM_CAPSULE), int(G.mjGEOM_CYLINDER)):
            a = R[:, 2]
            radial = sz[0] if t == G.mjGEOM_CAPSULE else sz[0] * np.sqrt(np.clip(1 - a**2, 0, 1))
            half = sz[1] * np.abs(a) + radial
        elif t == G.mjGEOM_ELLIPSOID:
            half = np.sqrt(((R * sz[None, :]) ** 2).sum(1))
        else:  # box
            half = np.abs(R) @ sz
        los.append(c - half)
        his.append(c + half)
    if not los:
        return np.zeros(3), np.zeros(3)
    return np.min(los, axis=0), np.max(his, axis=0)


def _mesh_world_verts(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> np.ndarray:
    mid = model.geom_dataid[g]
    a, n = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
    v = model.mesh_vert[a : a + n]  # [V, 3] in geom frame
    return v @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]


def spec_bounds(spec: mujoco.MjSpec, *, collision_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (lo [3], hi [3]) of a standalone object spec at its default pose."""
    model = spec.copy().compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    ids = collision_geom_ids(model) if collision_only else None
    return world_aabb(model, data, ids)


def normalise_mass(spec: mujoco.MjSpec, target: float) -> float:
    """Rescale every mass-bearing geom so the object's total mass equals ``target`` (kg). Returns the factor."""
    model = spec.copy().compile()
    total = float(model.body_mass.sum())
    if total <= 0:
        return 1.0
    r = target / total
    for g in spec.geoms:
        if g.contype == 0 and g.conaffinity == 0:
            continue
        if not math.isnan(g.mass) and g.mass > 0:
            g.mass = g.mass * r
        else:
            g.density = g.density * r
    for b in spec.bodies:
        if b.explicitinertial and b.mass > 0:
            b.mass = b.mass * r
            b.inertia = (np.asarray(b.inertia) * r).tolist()
    return r


def exclude_internal(spec: mujoco.MjSpec) -> int:
    """Exclude contacts between every pair of bodies inside the object (its parts never collide).

    MuJoCo filters parent-child contacts only while the parent is not welded to the world, so a fixed
    cabinet's door would otherwise rub on its carcass. Returns the number of pairs added.
    """
    root = spec.body("root")
    bodies = [root, *root.find_all(mujoco.mjtObj.mjOBJ_BODY)]
    bodies = [b for b in bodies if len(b.geoms) > 0]
    n = 0
    for i, a in enumerate(bodies):
        for b in bodies[i + 1 :]:
            spec.add_exclude(bodyname1=a.name, bodyname2=b.name)
            n += 1
    return n


HARD_LIMIT_SOLIMP = [0.99, 0.999, 0.001, 0.5, 2.0]
"""Joint-limit impedance for light moving parts (knobs, triggers): default limits are soft at 120 Hz."""


def harden_limits(spec: mujoco.MjSpec) -> None:
    """Give every limited joint of the object a stiff end stop."""
    for j in spec.joints:
        if j.type != mujoco.mjtJoint.mjJNT_FREE:
            j.solimp_limit = list(HARD_LIMIT_SOLIMP)
