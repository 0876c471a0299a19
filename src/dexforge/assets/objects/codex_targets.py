"""Target objects of the CoDex tasks ``codex/<name>``: what a functional tool acts on.

Each target is a fixed, procedural object with one site ``target`` on the surface the tool must act on; the
site's **+z axis** is the surface's outward normal (the side the tool's effect should come from). The six
CoDex tasks (``dexforge.recipes.codex_tasks``) place one of these in front of the robot:

========================  =====================  ===================================================
task                      tool                   target (``target`` site)
========================  =====================  ===================================================
illuminate the toy        functional/flashlight  codex/toy_sloth (its face, normal -x: towards the robot)
spray the whiteboard      functional/spray_bottle codex/whiteboard (the board's centre, normal -x)
spray the plant           functional/spray_bottle codex/potted_plant (the foliage, normal -x)
clean the keyboard        functional/air_duster  codex/keyboard (between the key rows, normal +z)
glue the blocks           functional/hot_glue_gun codex/wood_blocks (the seam on top, normal +z)
grind salt on the beans   functional/salt_grinder codex/bean_plate (the beans, normal +z)
========================  =====================  ===================================================
"""

from __future__ import annotations

from dexforge.assets.objects._procedural import register_procedural
from dexforge.assets.objects._spec import G, geom, material, quat_z_to, site
from dexforge.assets.objects.base import ObjectInfo

TARGET_SITE = "target"
"""Site key (and name) of the surface point a tool acts on; its +z axis is the outward surface normal."""


def _target(body, pos, normal):
    site(body, TARGET_SITE, pos, quat=quat_z_to(normal), size=0.006, rgba=(0.9, 0.9, 0.1, 0.9))


def _draw_whiteboard(spec, root, rgba):
    frame = material(spec, "frame", (0.6, 0.6, 0.65, 1))
    board = material(spec, "board", rgba, specular=0.6)
    geom(root, G.mjGEOM_BOX, (0.06, 0.2, 0.01), (0, 0, 0.01), mat=frame)  # foot
    geom(root, G.mjGEOM_BOX, (0.008, 0.02, 0.035), (0, 0, 0.055), mat=frame)  # post
    geom(root, G.mjGEOM_BOX, (0.012, 0.18, 0.11), (0, 0, 0.2), mat=board)  # board, faces -x
    geom(root, G.mjGEOM_BOX, (0.014, 0.185, 0.006), (0, 0, 0.313), mat=frame)
    _target(root, (-0.012, 0, 0.25), (-1, 0, 0))


def _draw_potted_plant(spec, root, rgba):
    pot = material(spec, "pot", (0.65, 0.35, 0.2, 1))
    leaf = material(spec, "leaf", rgba)
    geom(root, G.mjGEOM_CYLINDER, (0.05, 0.05), (0, 0, 0.05), mat=pot)
    geom(root, G.mjGEOM_CYLINDER, (0.006, 0.05), (0, 0, 0.15), rgba=(0.3, 0.5, 0.2, 1))  # stem
    geom(root, G.mjGEOM_ELLIPSOID, (0.06, 0.07, 0.05), (0, 0, 0.22), mat=leaf)  # foliage
    _target(root, (-0.06, 0, 0.22), (-1, 0, 0))


def _draw_keyboard(spec, root, rgba):
    case = material(spec, "case", rgba)
    key = material(spec, "key", (0.85, 0.85, 0.88, 1))
    geom(root, G.mjGEOM_BOX, (0.065, 0.17, 0.008), (0, 0, 0.008), mat=case)
    for r in range(4):
        geom(root, G.mjGEOM_BOX, (0.01, 0.155, 0.004), (-0.045 + 0.03 * r, 0, 0.02), mat=key, role="visual")
    _target(root, (0, 0, 0.024), (0, 0, 1))


def _draw_wood_blocks(spec, root, rgba):
    wood = material(spec, "wood", rgba)
    geom(root, G.mjGEOM_BOX, (0.03, 0.03, 0.03), (0, -0.031, 0.03), mat=wood)
    geom(root, G.mjGEOM_BOX, (0.03, 0.03, 0.03), (0, 0.031, 0.03), mat=wood)
    _target(root, (0, 0, 0.06), (0, 0, 1))


def _draw_bean_plate(spec, root, rgba):
    plate = material(spec, "plate", (0.95, 0.95, 0.95, 1))
    bean = material(spec, "bean", rgba)
    geom(root, G.mjGEOM_CYLINDER, (0.09, 0.006), (0, 0, 0.006), mat=plate)
    for k, (x, y) in enumerate(((0.0, 0.0), (0.03, 0.012), (-0.025, 0.02), (0.01, -0.03), (-0.02, -0.018))):
        geom(root, G.mjGEOM_ELLIPSOID, (0.012, 0.007, 0.006), (x, y, 0.017), mat=bean, role="visual",
             quat=[1, 0, 0, 0.3 * k])
    _target(root, (0, 0, 0.02), (0, 0, 1))


def _draw_toy_sloth(spec, root, rgba):
    fur = material(spec, "fur", rgba)
    face = material(spec, "face", (0.9, 0.8, 0.65, 1))
    geom(root, G.mjGEOM_ELLIPSOID, (0.035, 0.04, 0.05), (0, 0, 0.05), mat=fur)  # body
    geom(root, G.mjGEOM_SPHERE, (0.032,), (0, 0, 0.125), mat=fur)  # head
    geom(root, G.mjGEOM_ELLIPSOID, (0.008, 0.022, 0.016), (-0.027, 0, 0.125), mat=face, role="visual")
    _target(root, (-0.034, 0, 0.125), (-1, 0, 0))


def _info(name, category, size, mass, description, tags):
    return ObjectInfo(id=f"codex/{name}", kind="everyday", category=category, size=size, mass=mass,
                      graspable=False, description=description, sites={TARGET_SITE: TARGET_SITE},
                      fixed_base=True, tags=tags)  # fixed: "upright" (a placement rule) does not apply


_CATALOG = [
    (_info("whiteboard", "furniture", (0.12, 0.4, 0.32), 1.5,
           "a small standing whiteboard; its writing surface faces -x (towards the robot)", ("spray", "write")),
     _draw_whiteboard, (0.97, 0.97, 0.97, 1)),
    (_info("potted_plant", "plant", (0.12, 0.14, 0.27), 0.8,
           "a potted plant with green foliage above a terracotta pot", ("spray", "water")),
     _draw_potted_plant, (0.2, 0.6, 0.25, 1)),
    (_info("keyboard", "electronics", (0.13, 0.34, 0.024), 0.6,
           "a computer keyboard lying flat with four rows of keys; dust collects between the keys",
           ("clean", "type")), _draw_keyboard, (0.15, 0.15, 0.17, 1)),
    (_info("wood_blocks", "toy", (0.06, 0.122, 0.06), 0.2,
           "two wooden blocks side by side; glue goes on the seam between them on top", ("glue", "stack")),
     _draw_wood_blocks, (0.8, 0.6, 0.35, 1)),
    (_info("bean_plate", "food", (0.18, 0.18, 0.023), 0.4,
           "a white plate of cooked beans that need salt", ("season", "salt", "eat")),
     _draw_bean_plate, (0.55, 0.3, 0.15, 1)),
    (_info("toy_sloth", "toy", (0.07, 0.08, 0.157), 0.15,
           "a plush toy sloth sitting upright; its face looks -x (towards the robot)", ("illuminate", "play")),
     _draw_toy_sloth, (0.55, 0.45, 0.35, 1)),
]

for _i, _d, _c in _CATALOG:
    register_procedural(_i, _d, _c)

TARGET_IDS = tuple(i.id for i, _, _ in _CATALOG)

__all__ = ["TARGET_IDS", "TARGET_SITE"]
