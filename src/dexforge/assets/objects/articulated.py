"""Procedural articulated furniture/appliances ``articulated/<name>`` (fixed base, table-top sized).

Every object faces -x (towards a robot standing at negative x), its origin is the bottom centre of the
carcass, and every joint has a handle body (a bar the hand can hook or grasp) with a ``<handle>_site``
site at the grasp point. Joint values are 0 when closed and positive when open.
"""

from __future__ import annotations

import mujoco

from dexforge.assets.objects._procedural import register_procedural
from dexforge.assets.objects._spec import G, geom, material, quat_z_to, site
from dexforge.assets.objects.base import JointInfo, ObjectInfo

WOOD = 700.0  # kg/m^3, MDF/plywood
J = mujoco.mjtJoint


def _board(body, half, pos, mat, density=WOOD):
    return geom(body, G.mjGEOM_BOX, half, pos, mat=mat, density=density, condim=3,
                friction=(1.0, 0.005, 0.0001))


def _joint(body: mujoco.MjsBody, name: str, jtype, axis, rng, *, damping: float, frictionloss: float,
           armature: float = 0.01) -> mujoco.MjsJoint:
    j = body.add_joint(name=name, type=jtype, axis=list(axis), range=list(rng))
    j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    j.damping = [damping, 0.0, 0.0]
    j.frictionloss = frictionloss
    j.armature = armature
    return j


def _bar_handle(parent: mujoco.MjsBody, name: str, pos, *, along, length: float, standoff: float,
                mat: str) -> mujoco.MjsBody:
    """A bar handle body: a capsule parallel to ``along`` ('y' or 'z') held ``standoff`` in front (-x)."""
    h = parent.add_body(name=name, pos=list(pos))
    axis = (0, 1, 0) if along == "y" else (0, 0, 1)
    geom(h, G.mjGEOM_CAPSULE, (0.008, length / 2), (-standoff, 0, 0), quat=quat_z_to(axis), mat=mat,
         density=2000.0, condim=3, friction=(1.0, 0.005, 0.0001))
    for sgn in (-1, 1):
        off = [0.0, 0.0, 0.0]
        off[1 if along == "y" else 2] = sgn * (length / 2 - 0.01)
        off[0] = -standoff / 2
        geom(h, G.mjGEOM_BOX, (standoff / 2, 0.005, 0.005), off, mat=mat, density=2000.0, condim=3)
    site(h, f"{name}_site", (-standoff, 0, 0), size=0.006)
    return h


def _carcass(root, W, D, H, t, mat, *, open_front=True, shelf=False):
    _board(root, (D / 2, W / 2, t / 2), (0, 0, t / 2), mat)  # bottom
    _board(root, (D / 2, W / 2, t / 2), (0, 0, H - t / 2), mat)  # top
    for sgn in (-1, 1):
        _board(root, (D / 2, t / 2, H / 2 - t), (0, sgn * (W / 2 - t / 2), H / 2), mat)  # sides
    _board(root, (t / 2, W / 2 - t, H / 2 - t), (D / 2 - t / 2, 0, H / 2), mat)  # back
    if shelf:
        _board(root, (D / 2 - t, W / 2 - t, t / 2), (t / 2, 0, H / 2), mat)


# ------------------------------------------------------------------------------------------- cabinet


def _draw_cabinet(spec, root, rgba):
    W, D, H, t = 0.4, 0.35, 0.45, 0.015
    wood = material(spec, "wood", rgba)
    metal = material(spec, "metal", (0.7, 0.7, 0.72, 1), specular=0.8, shininess=0.8)
    _carcass(root, W, D, H, t, wood, shelf=True)
    door = root.add_body(name="door", pos=[-D / 2 - t / 2, W / 2, 0])
    _joint(door, "door_hinge", J.mjJNT_HINGE, (0, 0, -1), (0.0, 2.0), damping=0.5, frictionloss=0.05)
    _board(door, (t / 2, W / 2 - 0.001, H / 2 - 0.001), (0, -W / 2, H / 2), wood)
    _bar_handle(door, "door_handle", (-t / 2, -W + 0.04, H / 2), along="z", length=0.12, standoff=0.03, mat=metal)


def _draw_drawer(spec, root, rgba):
    W, D, H, t = 0.4, 0.4, 0.25, 0.015
    wood = material(spec, "wood", rgba)
    front = material(spec, "front", (0.92, 0.9, 0.85, 1))
    metal = material(spec, "metal", (0.7, 0.7, 0.72, 1), specular=0.8, shininess=0.8)
    _carcass(root, W, D, H, t, wood)
    dw, dd, dh = W - 2 * t - 0.006, D - t - 0.01, H - 2 * t - 0.02
    drawer = root.add_body(name="drawer", pos=[-D / 2, 0, t + 0.002])
    _joint(drawer, "drawer_slide", J.mjJNT_SLIDE, (-1, 0, 0), (0.0, 0.28), damping=3.0, frictionloss=0.5)
    _board(drawer, (t / 2, W / 2 - 0.001, (H - 2 * t) / 2 - 0.001), (-t / 2, 0, (H - 2 * t) / 2 - 0.002), front)
    _board(drawer, (dd / 2, dw / 2, 0.005), (dd / 2, 0, 0.005), wood)  # bottom
    for sgn in (-1, 1):
        _board(drawer, (dd / 2, 0.005, dh / 2), (dd / 2, sgn * (dw / 2 - 0.005), dh / 2), wood)
    _board(drawer, (0.005, dw / 2, dh / 2), (dd - 0.005, 0, dh / 2), wood)  # back
    _bar_handle(drawer, "drawer_handle", (-t, 0, (H - 2 * t) / 2), along="y", length=0.14, standoff=0.03,
                mat=metal)


def _draw_microwave(spec, root, rgba):
    W, D, H, t = 0.5, 0.36, 0.3, 0.012
    body = material(spec, "shell", rgba, specular=0.5, shininess=0.5)
    dark = material(spec, "glass", (0.1, 0.1, 0.12, 0.85), specular=0.9, shininess=0.9)
    metal = material(spec, "metal", (0.75, 0.75, 0.78, 1), specular=0.8, shininess=0.8)
    panel_w = 0.12
    _carcass(root, W, D, H, t, body)
    # control panel closes the front on the -y side
    _board(root, (t / 2, panel_w / 2 - t / 2, H / 2 - t), (-D / 2 + t / 2, -W / 2 + panel_w / 2 + t / 2, H / 2), body)
    _board(root, (D / 2 - t, 0.004, H / 2 - t), (0, -W / 2 + panel_w, H / 2), body)  # cavity wall
    for i in range(4):
        geom(root, G.mjGEOM_BOX, (0.002, 0.03, 0.012), (-D / 2 - 0.001, -W / 2 + panel_w / 2, 0.22 - 0.045 * i),
             role="visual", rgba=(0.25, 0.25, 0.28, 1))
    geom(root, G.mjGEOM_CYLINDER, (0.13, 0.003), (0.0, panel_w / 2, t + 0.004), role="visual",
         rgba=(0.85, 0.85, 0.8, 0.8))  # turntable
    wd = W - panel_w
    door = root.add_body(name="door", pos=[-D / 2 - t / 2, W / 2, 0])
    _joint(door, "door_hinge", J.mjJNT_HINGE, (0, 0, -1), (0.0, 1.9), damping=0.4, frictionloss=0.05)
    _board(door, (t / 2, wd / 2 - 0.001, H / 2 - 0.001), (0, -wd / 2, H / 2), body, density=1500.0)
    geom(door, G.mjGEOM_BOX, (0.001, wd / 2 - 0.05, H / 2 - 0.05), (-t / 2 - 0.001, -wd / 2 + 0.01, H / 2),
         role="visual", mat=dark)
    _bar_handle(door, "door_handle", (-t / 2, -wd + 0.025, H / 2), along="z", length=0.16, standoff=0.025,
                mat=metal)


def _draw_laptop(spec, root, rgba):
    W, D, hb, hl = 0.32, 0.22, 0.018, 0.007
    shell = material(spec, "aluminium", rgba, specular=0.7, shininess=0.7)
    geom(root, G.mjGEOM_BOX, (D / 2, W / 2, hb / 2), (0, 0, hb / 2), mat=shell, condim=3)
    geom(root, G.mjGEOM_BOX, (D / 2 - 0.06, W / 2 - 0.02, 0.0005), (0.025, 0, hb + 0.0002), role="visual",
         rgba=(0.12, 0.12, 0.13, 1))  # keyboard
    geom(root, G.mjGEOM_BOX, (0.035, 0.05, 0.0005), (-D / 2 + 0.045, 0, hb + 0.0002), role="visual",
         rgba=(0.55, 0.55, 0.58, 1))  # trackpad
    lid = root.add_body(name="lid", pos=[D / 2, 0, hb])
    _joint(lid, "lid_hinge", J.mjJNT_HINGE, (0, 1, 0), (0.0, 2.0), damping=0.2, frictionloss=0.8)
    geom(lid, G.mjGEOM_BOX, (D / 2, W / 2, hl / 2), (-D / 2, 0, hl / 2 + 0.0005), mat=shell, condim=3)
    geom(lid, G.mjGEOM_BOX, (D / 2 - 0.012, W / 2 - 0.012, 0.0005), (-D / 2, 0, 0.0002), role="visual",
         rgba=(0.05, 0.07, 0.1, 1))  # screen (faces the keyboard when closed)
    h = lid.add_body(name="lid_handle", pos=[-D, 0, hl / 2])
    geom(h, G.mjGEOM_BOX, (0.004, 0.04, hl / 2), (-0.002, 0, 0.0005), mat=shell, density=1500.0, condim=3)
    site(h, "lid_handle_site", (-0.004, 0, 0), size=0.006)


_FURN = dict(fixed_base=True, graspable=False)

_CATALOG = [
    (ObjectInfo(id="articulated/cabinet", kind="articulated", category="furniture", size=(0.403, 0.4, 0.45),
                mass=11.0, description="a small wooden cabinet (45 cm tall) with a hinged door opening towards "
                "-x and a shelf inside; pull the vertical bar handle to open", container=True,
                joints=(JointInfo("door_hinge", "hinge", (0.0, 2.0), handle="door_handle", closed=0.0),),
                tags=("open", "close", "pull", "push", "place"), **_FURN), _draw_cabinet, (0.7, 0.55, 0.38, 1)),
    (ObjectInfo(id="articulated/drawer", kind="articulated", category="furniture", size=(0.453, 0.4, 0.25),
                mass=9.0, description="a wooden chest with one drawer that slides out towards -x (up to 28 cm); "
                "objects can be placed in the open drawer", container=True,
                joints=(JointInfo("drawer_slide", "slide", (0.0, 0.28), handle="drawer_handle", closed=0.0),),
                tags=("open", "close", "pull", "push", "place"), **_FURN), _draw_drawer, (0.6, 0.45, 0.3, 1)),
    (ObjectInfo(id="articulated/microwave", kind="articulated", category="appliance", size=(0.405, 0.5, 0.3),
                mass=12.0, description="a microwave oven; its door is hinged on the +y side and opens towards "
                "-x; objects can be placed inside", container=True,
                joints=(JointInfo("door_hinge", "hinge", (0.0, 1.9), handle="door_handle", closed=0.0),),
                tags=("open", "close", "pull", "push", "place"), **_FURN), _draw_microwave, (0.9, 0.9, 0.9, 1)),
    (ObjectInfo(id="articulated/laptop", kind="articulated", category="electronics", size=(0.228, 0.32, 0.026),
                mass=1.5, description="a closed laptop; lift the front edge of the lid (hinge at the back, +x) "
                "to open it up to 115 degrees",
                joints=(JointInfo("lid_hinge", "hinge", (0.0, 2.0), handle="lid_handle", closed=0.0),),
                tags=("open", "close", "lift", "push"), **_FURN), _draw_laptop, (0.72, 0.73, 0.76, 1)),
]

for _i, _d, _c in _CATALOG:
    register_procedural(_i, _d, _c)

ARTICULATED_IDS = tuple(i.id for i, _, _ in _CATALOG)
