"""Everyday household objects ``everyday/<name>`` at real-world sizes and masses.

Visuals are procedural meshes (solids of revolution, swept tubes) or primitives; collision is convex:
a mesh geom collides through its convex hull, and hollow containers (bowl, plate, mug, cup) are built from
a base disc plus a ring of tilted boxes so other objects can sit inside them.
"""

from __future__ import annotations

import math

import numpy as np

from dexforge.assets.objects._procedural import register_procedural, ring_wall, segment
from dexforge.assets.objects._spec import G, add_mesh, geom, material, quat_axis_angle, quat_z_to
from dexforge.assets.objects.base import ObjectInfo
from dexforge.assets.objects.meshgen import lathe, orient_outward, rotate, tube

_ROT_Z_TO_X = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # maps +z onto +x

PICK = ("grasp", "lift", "place", "push")


def _info(name: str, category: str, size, mass: float, description: str, tags, **kw) -> ObjectInfo:
    return ObjectInfo(id=f"everyday/{name}", kind="everyday", category=category, size=tuple(size), mass=mass,
                      graspable=kw.pop("graspable", True), description=description, tags=tuple(tags), **kw)


def _shell_profile(r_out, z_levels: np.ndarray, wall: float, floor: float) -> np.ndarray:
    """(r, z) lathe profile of an open-top container: outer skin up, rim, inner skin down to the axis."""
    outer = [(r_out(z), z) for z in z_levels]
    top = z_levels[-1]
    inner_z = np.linspace(floor, top, len(z_levels))[::-1]
    inner = [(max(r_out(z) - wall, 1e-4), z) for z in inner_z]
    return np.array([(0.0, 0.0), *outer, *inner, (0.0, floor)])


# ------------------------------------------------------------------------------------------------ fruit


def _fruit_profile(radius: float, height: float, dimple: float, n: int = 24) -> np.ndarray:
    phi = np.linspace(-np.pi / 2, np.pi / 2, n)  # [n]
    r = radius * np.cos(phi)
    z = height / 2 * (1 + np.sin(phi))
    bump = np.exp(-((r / (0.3 * radius)) ** 2))
    z = z - dimple * bump * (phi > 0) + dimple * bump * (phi < 0)
    r[0] = r[-1] = 0.0
    return np.stack([r, z], axis=1)


def _draw_apple(spec, root, rgba):
    v, f = lathe(_fruit_profile(0.04, 0.084, 0.008), 32)
    geom(root, G.mjGEOM_MESH, (), mesh=add_mesh(spec, "apple", v, f), mat=material(spec, "skin", rgba))
    geom(root, G.mjGEOM_CYLINDER, (0.002, 0.008), (0, 0, 0.08), role="visual", rgba=(0.35, 0.22, 0.1, 1))


def _draw_orange(spec, root, rgba):
    v, f = lathe(_fruit_profile(0.0375, 0.075, 0.002), 32)
    geom(root, G.mjGEOM_MESH, (), mesh=add_mesh(spec, "orange", v, f), mat=material(spec, "peel", rgba))


def _lying_spindle(length: float, radius: float, pointy: float, n: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """Spindle (lemon, egg) lying along x; ``pointy`` > 0 sharpens the ends."""
    t = np.linspace(0, np.pi, n)
    z = -length / 2 * np.cos(t)
    r = radius * np.sin(t) ** (1 - pointy)
    r[0] = r[-1] = 0.0
    v, f = lathe(np.stack([r, z], 1), 32)
    return rotate(v, _ROT_Z_TO_X), f


def _draw_lemon(spec, root, rgba):
    v, f = _lying_spindle(0.085, 0.029, 0.35)
    geom(root, G.mjGEOM_MESH, (), mesh=add_mesh(spec, "lemon", v, f), mat=material(spec, "peel", rgba))


def _draw_egg(spec, root, rgba):
    t = np.linspace(0, np.pi, 24)
    z = -0.029 * np.cos(t)
    r = 0.0215 * np.sin(t) * (1 - 0.12 * np.cos(t))
    r[0] = r[-1] = 0.0
    v, f = lathe(np.stack([r, z], 1), 32)
    geom(root, G.mjGEOM_MESH, (), mesh=add_mesh(spec, "egg", rotate(v, _ROT_Z_TO_X), f),
         mat=material(spec, "shell", rgba))


def _draw_banana(spec, root, rgba):
    s = np.linspace(0, 1, 13)  # [K]
    bend = 0.95  # rad of arc
    R = 0.19 / (2 * math.sin(bend / 2))  # arc radius giving a 19 cm chord
    ang = (s - 0.5) * bend
    radii = 0.0055 + 0.0125 * np.sin(np.pi * s) ** 0.6  # [K]
    path = np.stack([R * np.sin(ang), -R * np.cos(ang) + R, radii], axis=1)  # [K, 3], bottom touches z=0
    v, f = tube(path, radii, 18)
    geom(root, G.mjGEOM_MESH, (), mesh=add_mesh(spec, "banana", v, f), mat=material(spec, "peel", rgba),
         role="visual")
    idx = [0, 2, 4, 6, 8, 10, 12]
    for a, b in zip(idx[:-1], idx[1:], strict=True):
        rad = float(min(radii[a], radii[b]))
        pa, pb = path[a].copy(), path[b].copy()
        pa[2] = pb[2] = rad
        segment(root, G.mjGEOM_CAPSULE, pa, pb, rad, role="collision")
    tip = path[-1] + np.array([0.006, 0.004, 0.0])
    segment(root, G.mjGEOM_CYLINDER, path[-1], tip, 0.003, role="visual", rgba=(0.3, 0.22, 0.1, 1))


# ---------------------------------------------------------------------------------------- containers


def _draw_bowl(spec, root, rgba):
    def r_out(z):
        return 0.03 + 0.05 * (max(z, 0.0) / 0.06) ** 0.6

    prof = _shell_profile(r_out, np.linspace(0, 0.06, 14), 0.005, 0.006)
    v, f = lathe(prof, 40)
    geom(root, G.mjGEOM_MESH, (), mesh=add_mesh(spec, "bowl", v, f), mat=material(spec, "ceramic", rgba),
         role="visual")
    geom(root, G.mjGEOM_CYLINDER, (0.032, 0.003), (0, 0, 0.003), role="collision")
    zs = [0.003, 0.022, 0.06]
    ring_wall(root, [(r_out(z), z) for z in zs], 10, 0.006)


def _draw_plate(spec, root, rgba):
    prof = np.array([(0, 0), (0.06, 0), (0.062, 0.004), (0.09, 0.008), (0.12, 0.02), (0.116, 0.02),
                     (0.086, 0.011), (0.06, 0.0065), (0, 0.0065)])
    v, f = lathe(prof, 48)
    geom(root, G.mjGEOM_MESH, (), mesh=add_mesh(spec, "plate", v, f), mat=material(spec, "ceramic", rgba),
         role="visual")
    geom(root, G.mjGEOM_CYLINDER, (0.088, 0.0035), (0, 0, 0.0035), role="collision")
    ring_wall(root, [(0.09, 0.006), (0.12, 0.02)], 12, 0.005)


def _draw_mug(spec, root, rgba):
    r, h = 0.041, 0.095

    def r_out(z):
        return r

    v, f = lathe(_shell_profile(r_out, np.linspace(0, h, 6), 0.005, 0.008), 40)
    mat = material(spec, "glaze", rgba)
    geom(root, G.mjGEOM_MESH, (), mesh=add_mesh(spec, "mug", v, f), mat=mat, role="visual")
    t = np.linspace(-np.pi / 2, np.pi / 2, 15)
    hp = np.stack([np.zeros_like(t), r - 0.003 + 0.03 * np.cos(t), 0.05 + 0.026 * np.sin(t)], 1)  # [15, 3]
    hv, hf = tube(hp, 0.006, 12)
    geom(root, G.mjGEOM_MESH, (), mesh=add_mesh(spec, "mug_handle", hv, hf), mat=mat, role="visual")
    geom(root, G.mjGEOM_CYLINDER, (r - 0.002, 0.004), (0, 0, 0.004), role="collision")
    ring_wall(root, [(r, 0.0), (r, h)], 12, 0.006)
    geom(root, G.mjGEOM_BOX, (0.006, 0.006, 0.022), (0, r + 0.027, 0.05), role="collision")
    geom(root, G.mjGEOM_BOX, (0.006, 0.016, 0.006), (0, r + 0.012, 0.074), role="collision")
    geom(root, G.mjGEOM_BOX, (0.006, 0.016, 0.006), (0, r + 0.012, 0.026), role="collision")


def _draw_cup(spec, root, rgba):
    h, rb, rt = 0.095, 0.028, 0.04

    def r_out(z):
        return rb + (rt - rb) * z / h

    v, f = lathe(_shell_profile(r_out, np.linspace(0, h, 6), 0.002, 0.003), 40)
    geom(root, G.mjGEOM_MESH, (), mesh=add_mesh(spec, "cup", v, f), mat=material(spec, "plastic", rgba),
         role="visual")
    geom(root, G.mjGEOM_CYLINDER, (rb, 0.0025), (0, 0, 0.0025), role="collision")
    ring_wall(root, [(rb, 0.0), (rt, h)], 12, 0.004)


def _bottle(spec, root, rgba, *, r_body, h_body, r_neck, h_shoulder, h_total, cap_rgba, cap_h):
    """Lathe visual; collision = body cylinder + shoulder frustum (convex mesh) + neck cylinder."""
    z_sh = h_body + h_shoulder
    t = np.linspace(0, 1, 8)
    shoulder = [(r_neck + (r_body - r_neck) * math.cos(x * math.pi / 2), h_body + h_shoulder * x) for x in t]
    prof = np.array([(0, 0), (r_body * 0.92, 0), (r_body, 0.006), *shoulder, (r_neck, h_total - cap_h),
                     (0, h_total - cap_h)])
    v, f = lathe(prof, 36)
    geom(root, G.mjGEOM_MESH, (), mesh=add_mesh(spec, "bottle", v, f), role="visual",
         mat=material(spec, "glass", rgba, specular=0.8, shininess=0.9, reflectance=0.1))
    geom(root, G.mjGEOM_CYLINDER, (r_body, h_body / 2), (0, 0, h_body / 2), role="collision")
    fr = np.array([(0, h_body), (r_body, h_body), (r_neck, z_sh), (0, z_sh)])
    fv, ff = lathe(fr, 16)
    geom(root, G.mjGEOM_MESH, (), mesh=add_mesh(spec, "shoulder", fv, ff), role="collision")
    neck_h = h_total - z_sh
    geom(root, G.mjGEOM_CYLINDER, (r_neck, (neck_h - cap_h) / 2), (0, 0, z_sh + (neck_h - cap_h) / 2),
         role="collision")
    geom(root, G.mjGEOM_CYLINDER, (r_neck * 1.12, cap_h / 2), (0, 0, h_total - cap_h / 2), rgba=cap_rgba)


def _draw_bottle(spec, root, rgba):
    _bottle(spec, root, rgba, r_body=0.035, h_body=0.16, r_neck=0.0135, h_shoulder=0.045, h_total=0.25,
            cap_rgba=(0.75, 0.6, 0.2, 1), cap_h=0.012)


def _draw_water_bottle(spec, root, rgba):
    _bottle(spec, root, rgba, r_body=0.0325, h_body=0.155, r_neck=0.0145, h_shoulder=0.035, h_total=0.21,
            cap_rgba=(0.95, 0.95, 0.95, 1), cap_h=0.014)


def _draw_can(spec, root, rgba):
    r, h = 0.033, 0.122
    geom(root, G.mjGEOM_CYLINDER, (r, h / 2), (0, 0, h / 2), mat=material(spec, "label", rgba))
    alu = (0.8, 0.8, 0.82, 1)
    geom(root, G.mjGEOM_CYLINDER, (r * 0.97, 0.003), (0, 0, h - 0.0025), role="visual", rgba=alu)
    geom(root, G.mjGEOM_CYLINDER, (r * 0.97, 0.003), (0, 0, 0.0025), role="visual", rgba=alu)


def _draw_jar(spec, root, rgba):
    r, h, lid = 0.0425, 0.1, 0.016
    geom(root, G.mjGEOM_CYLINDER, (r, (h - lid) / 2), (0, 0, (h - lid) / 2),
         mat=material(spec, "glass", (0.85, 0.9, 0.9, 0.55), specular=0.8, shininess=0.9))
    geom(root, G.mjGEOM_CYLINDER, (0.036, (h - lid) / 2 - 0.006), (0, 0, (h - lid) / 2), role="visual",
         rgba=(0.75, 0.35, 0.15, 1))  # jam
    geom(root, G.mjGEOM_CYLINDER, (r * 1.03, lid / 2), (0, 0, h - lid / 2), mat=material(spec, "lid", rgba))


# ------------------------------------------------------------------------------------ tools, stationery


def _draw_pen(spec, root, rgba):
    r, L = 0.005, 0.14
    q = quat_z_to((1, 0, 0))
    geom(root, G.mjGEOM_CAPSULE, (r, L / 2 - r), (0, 0, r), quat=q, mat=material(spec, "barrel", rgba))
    geom(root, G.mjGEOM_CYLINDER, (0.0052, 0.012), (-0.045, 0, r), quat=q, role="visual",
         rgba=(0.1, 0.1, 0.1, 1))
    geom(root, G.mjGEOM_BOX, (0.018, 0.0012, 0.001), (-0.04, 0, 2 * r + 0.0008), role="visual",
         rgba=(0.1, 0.1, 0.1, 1))  # clip


def _draw_marker(spec, root, rgba):
    r = 0.009
    q = quat_z_to((1, 0, 0))
    geom(root, G.mjGEOM_CYLINDER, (r, 0.045), (-0.02, 0, r), quat=q, rgba=(0.95, 0.95, 0.95, 1))
    geom(root, G.mjGEOM_CYLINDER, (r * 1.06, 0.021), (0.045, 0, r * 1.06), quat=q,
         mat=material(spec, "cap", rgba))
    geom(root, G.mjGEOM_CYLINDER, (r * 1.01, 0.012), (-0.03, 0, r), quat=q, role="visual",
         mat=material(spec, "cap", rgba))  # label band


def _draw_book(spec, root, rgba):
    x, y, z, c = 0.23, 0.155, 0.03, 0.0025
    geom(root, G.mjGEOM_BOX, (x / 2, y / 2, z / 2), (0, 0, z / 2), role="collision")
    cover = material(spec, "cover", rgba)
    geom(root, G.mjGEOM_BOX, (x / 2, y / 2, c / 2), (0, 0, c / 2), role="visual", mat=cover)
    geom(root, G.mjGEOM_BOX, (x / 2, y / 2, c / 2), (0, 0, z - c / 2), role="visual", mat=cover)
    geom(root, G.mjGEOM_BOX, (c / 2, y / 2, z / 2), (-x / 2 + c / 2, 0, z / 2), role="visual", mat=cover)
    geom(root, G.mjGEOM_BOX, (x / 2 - 0.004, y / 2 - 0.003, z / 2 - c), (0.002, 0, z / 2), role="visual",
         rgba=(0.96, 0.94, 0.88, 1))


def _draw_hammer(spec, root, rgba):
    r = 0.014
    geom(root, G.mjGEOM_CYLINDER, (r, 0.14), (-0.015, 0, 0.015), quat=quat_z_to((1, 0, 0)), mass=0.15,
         mat=material(spec, "handle", rgba))
    geom(root, G.mjGEOM_BOX, (0.016, 0.055, 0.015), (0.14, 0, 0.015), mass=0.45,
         mat=material(spec, "steel", (0.55, 0.56, 0.6, 1), specular=0.8, shininess=0.8))
    geom(root, G.mjGEOM_BOX, (0.02, 0.008, 0.017), (0.125, 0, 0.017), role="visual",
         mat="steel")  # neck


def _draw_spoon(spec, root, rgba):
    steel = material(spec, "steel", rgba, specular=0.9, shininess=0.9, reflectance=0.2)
    geom(root, G.mjGEOM_BOX, (0.055, 0.006, 0.0015), (-0.03, 0, 0.0015), mat=steel)
    geom(root, G.mjGEOM_ELLIPSOID, (0.026, 0.018, 0.005), (0.05, 0, 0.005), mat=steel)


def _draw_sponge(spec, root, rgba):
    geom(root, G.mjGEOM_BOX, (0.055, 0.035, 0.0125), (0, 0, 0.0125), mat=material(spec, "foam", rgba),
         friction=(1.3, 0.01, 0.0002))
    geom(root, G.mjGEOM_BOX, (0.055, 0.035, 0.005), (0, 0, 0.03), rgba=(0.1, 0.45, 0.2, 1),
         friction=(1.3, 0.01, 0.0002))


# ----------------------------------------------------------------------------------------------- toys


def _draw_block(spec, root, rgba):
    geom(root, G.mjGEOM_BOX, (0.025, 0.025, 0.025), (0, 0, 0.025), mat=material(spec, "wood", rgba))


_RUBIK = [(0.95, 0.95, 0.95, 1), (0.95, 0.85, 0.1, 1), (0.8, 0.1, 0.1, 1), (1.0, 0.5, 0.05, 1),
          (0.1, 0.35, 0.85, 1), (0.1, 0.65, 0.25, 1)]


def _draw_rubik(spec, root, rgba):
    a = 0.0285
    geom(root, G.mjGEOM_BOX, (a, a, a), (0, 0, a), mat=material(spec, "body", rgba))
    cell = 2 * a / 3
    faces = [((0, 0, 1), (1, 0, 0), (0, 1, 0)), ((0, 0, -1), (1, 0, 0), (0, 1, 0)),
             ((1, 0, 0), (0, 1, 0), (0, 0, 1)), ((-1, 0, 0), (0, 1, 0), (0, 0, 1)),
             ((0, 1, 0), (1, 0, 0), (0, 0, 1)), ((0, -1, 0), (1, 0, 0), (0, 0, 1))]
    for (n, u, w), col in zip(faces, _RUBIK, strict=True):
        n, u, w = map(np.asarray, (n, u, w))
        half = np.abs(u) * cell * 0.42 + np.abs(w) * cell * 0.42 + np.abs(n) * 0.0006
        for i in (-1, 0, 1):
            for j in (-1, 0, 1):
                p = n * (a + 0.0004) + u * i * cell + w * j * cell + np.array([0, 0, a])
                geom(root, G.mjGEOM_BOX, half.tolist(), p.tolist(), role="visual", rgba=col)


def _draw_toy_car(spec, root, rgba):
    paint = material(spec, "paint", rgba, specular=0.6, shininess=0.7)
    geom(root, G.mjGEOM_BOX, (0.05, 0.0215, 0.009), (0, 0, 0.018), mat=paint)
    geom(root, G.mjGEOM_BOX, (0.024, 0.019, 0.008), (-0.006, 0, 0.035), mat=paint)
    geom(root, G.mjGEOM_BOX, (0.0245, 0.0192, 0.005), (-0.006, 0, 0.036), role="visual",
         rgba=(0.6, 0.8, 0.95, 0.9))  # windows
    tyre = (0.08, 0.08, 0.08, 1)
    for x in (-0.032, 0.032):
        for y in (-0.0215, 0.0215):
            geom(root, G.mjGEOM_CYLINDER, (0.009, 0.004), (x, y, 0.009), quat=quat_z_to((0, 1, 0)), rgba=tyre)


def _draw_carton(spec, root, rgba):
    w, hb, hg = 0.07, 0.16, 0.028
    geom(root, G.mjGEOM_BOX, (w / 2, w / 2, hb / 2), (0, 0, hb / 2), mat=material(spec, "carton", rgba))
    v = np.array([[-w / 2, -w / 2, hb], [w / 2, -w / 2, hb], [w / 2, w / 2, hb], [-w / 2, w / 2, hb],
                  [0, -w / 2, hb + hg], [0, w / 2, hb + hg]])
    f = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 4], [3, 5, 2], [1, 2, 5], [1, 5, 4], [0, 4, 5], [0, 5, 3]])
    v, f = orient_outward(v, f)
    geom(root, G.mjGEOM_MESH, (), mesh=add_mesh(spec, "gable", v, f), rgba=(0.95, 0.95, 0.95, 1))
    geom(root, G.mjGEOM_BOX, (0.002, w / 2, 0.004), (0, 0, hb + hg + 0.003), rgba=(0.95, 0.95, 0.95, 1))
    geom(root, G.mjGEOM_BOX, (w / 2 + 0.0005, w / 2 * 0.7, 0.03), (0, 0, 0.08), role="visual",
         rgba=(0.2, 0.4, 0.85, 1))  # label band


def _draw_remote(spec, root, rgba):
    geom(root, G.mjGEOM_BOX, (0.085, 0.024, 0.0095), (0, 0, 0.0095), mat=material(spec, "plastic", rgba))
    for i in range(4):
        for j in (-1, 0, 1):
            geom(root, G.mjGEOM_CYLINDER, (0.0042, 0.0012), (-0.04 + 0.02 * i, 0.012 * j, 0.0195), role="visual",
                 rgba=(0.55, 0.55, 0.58, 1))
    geom(root, G.mjGEOM_CYLINDER, (0.005, 0.0012), (0.06, 0.0, 0.0195), role="visual", rgba=(0.8, 0.1, 0.1, 1))


# ------------------------------------------------------------------------------------------- registry

_UP = dict(upright=True)
_CONT = dict(upright=True, container=True)

_CATALOG = [
    (_info("apple", "fruit", (0.08, 0.08, 0.075), 0.18, "a red apple, about 8 cm across",
           (*PICK, "stack", "handover")), _draw_apple, (0.78, 0.08, 0.08, 1)),
    (_info("orange", "fruit", (0.075, 0.075, 0.071), 0.2, "an orange (citrus fruit), about 7.5 cm across",
           (*PICK, "handover")), _draw_orange, (0.98, 0.55, 0.05, 1)),
    (_info("lemon", "fruit", (0.085, 0.058, 0.058), 0.11, "a yellow lemon lying on its side",
           PICK), _draw_lemon, (0.97, 0.88, 0.2, 1)),
    (_info("egg", "food", (0.058, 0.045, 0.045), 0.06, "a hen's egg lying on its side; fragile, grasp gently",
           PICK), _draw_egg, (0.93, 0.85, 0.72, 1)),
    (_info("banana", "fruit", (0.2, 0.045, 0.035), 0.12, "a curved yellow banana lying on its side",
           (*PICK, "handover")), _draw_banana, (0.96, 0.82, 0.2, 1)),
    (_info("tennis_ball", "toy", (0.067, 0.067, 0.067), 0.058, "a tennis ball (6.7 cm, 58 g); it rolls",
           (*PICK, "throw", "roll")), None, (0.8, 0.9, 0.15, 1)),
    (_info("bowl", "container", (0.16, 0.16, 0.06), 0.3, "a round ceramic bowl, 16 cm across; things can be "
           "placed inside it", (*PICK, "pour", "stack", "fill"), **_CONT), _draw_bowl, (0.92, 0.92, 0.88, 1)),
    (_info("plate", "container", (0.24, 0.24, 0.022), 0.45, "a flat dinner plate, 24 cm across; food can be "
           "placed on it", (*PICK, "stack", "fill"), **_CONT), _draw_plate, (0.96, 0.96, 0.96, 1)),
    (_info("mug", "container", (0.082, 0.118, 0.095), 0.33, "a ceramic coffee mug with a handle on its +y side",
           (*PICK, "pour", "fill", "hang"), **_CONT), _draw_mug, (0.2, 0.45, 0.75, 1)),
    (_info("cup", "container", (0.08, 0.08, 0.095), 0.05, "a light tapered plastic drinking cup (open top)",
           (*PICK, "pour", "fill", "stack"), **_CONT), _draw_cup, (0.9, 0.3, 0.35, 1)),
    (_info("bottle", "container", (0.07, 0.07, 0.25), 0.5, "a capped glass bottle (25 cm tall); grasp the body "
           "or the neck", (*PICK, "pour"), **_UP), _draw_bottle, (0.2, 0.5, 0.3, 0.8)),
    (_info("water_bottle", "container", (0.065, 0.065, 0.21), 0.52, "a full 0.5 l plastic water bottle with a "
           "white cap", (*PICK, "pour", "handover"), **_UP), _draw_water_bottle, (0.55, 0.75, 0.95, 0.6)),
    (_info("can", "container", (0.066, 0.066, 0.122), 0.37, "a full, sealed soda can (355 ml)",
           (*PICK, "stack", "handover"), **_UP), _draw_can, (0.8, 0.1, 0.12, 1)),
    (_info("jar", "container", (0.088, 0.088, 0.1), 0.35, "a closed glass jam jar with a metal lid (the lid "
           "does not come off)", (*PICK, "stack"), **_UP), _draw_jar, (0.8, 0.75, 0.3, 1)),
    (_info("pen", "stationery", (0.14, 0.01, 0.01), 0.015, "a ballpoint pen lying on the table",
           (*PICK, "rotate", "insert")), _draw_pen, (0.1, 0.2, 0.7, 1)),
    (_info("marker", "stationery", (0.13, 0.019, 0.019), 0.02, "a whiteboard marker with a coloured cap at +x",
           (*PICK, "rotate", "insert")), _draw_marker, (0.1, 0.5, 0.15, 1)),
    (_info("book", "stationery", (0.23, 0.155, 0.03), 0.5, "a closed hardcover book lying flat",
           (*PICK, "stack", "slide")), _draw_book, (0.55, 0.12, 0.1, 1)),
    (_info("hammer", "tool", (0.3, 0.11, 0.03), 0.6, "a claw hammer lying flat; wooden handle along -x, steel "
           "head at +x", (*PICK, "swing", "hit")), _draw_hammer, (0.72, 0.52, 0.3, 1)),
    (_info("spoon", "tool", (0.165, 0.036, 0.01), 0.03, "a steel tablespoon lying flat, bowl at +x",
           (*PICK, "scoop", "stir", "insert")), _draw_spoon, (0.8, 0.8, 0.83, 1)),
    (_info("sponge", "household", (0.11, 0.07, 0.035), 0.02, "a kitchen sponge with a green scouring side on top",
           (*PICK, "wipe", "stack")), _draw_sponge, (0.98, 0.85, 0.25, 1)),
    (_info("block", "toy", (0.05, 0.05, 0.05), 0.075, "a 5 cm wooden cube", (*PICK, "stack", "rotate")),
     _draw_block, (0.85, 0.6, 0.3, 1)),
    (_info("rubik_cube", "toy", (0.057, 0.057, 0.057), 0.1, "a 5.7 cm Rubik's cube (rigid, faces do not turn)",
           (*PICK, "stack", "rotate")), _draw_rubik, (0.05, 0.05, 0.05, 1)),
    (_info("toy_car", "toy", (0.1, 0.051, 0.043), 0.08, "a small die-cast toy car facing +x (wheels do not "
           "spin)", (*PICK, "handover")), _draw_toy_car, (0.85, 0.15, 0.1, 1)),
    (_info("milk_carton", "container", (0.07, 0.07, 0.195), 1.05, "a full 1 l gable-top milk carton",
           (*PICK, "pour"), **_UP), _draw_carton, (0.97, 0.97, 0.97, 1)),
    (_info("remote_control", "household", (0.17, 0.048, 0.021), 0.12, "a TV remote control lying face up",
           (*PICK, "rotate", "handover")), _draw_remote, (0.12, 0.12, 0.13, 1)),
]


def _draw_tennis(spec, root, rgba):
    geom(root, G.mjGEOM_SPHERE, (0.0335,), (0, 0, 0.0335), mat=material(spec, "felt", rgba),
         friction=(1.1, 0.01, 0.0005))
    geom(root, G.mjGEOM_ELLIPSOID, (0.0337, 0.0337, 0.0012), (0, 0, 0.0335), role="visual",
         quat=quat_axis_angle((1, 0, 0), 0.5), rgba=(0.97, 0.97, 0.95, 1))  # seam


for _info_, _draw, _rgba in _CATALOG:
    register_procedural(_info_, _draw or _draw_tennis, _rgba)

EVERYDAY_IDS = tuple(i.id for i, _, _ in _CATALOG)

__all__ = ["EVERYDAY_IDS"]
