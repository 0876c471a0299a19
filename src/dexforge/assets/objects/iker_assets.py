"""IKER's objects ``iker/<name>`` (shoes, a shoe rack, books, a shelf, a shoe box) at real-world sizes.

Every object is procedural (boxes and capsules) with the frame convention of the registry: origin at the
bottom centre, +x forward. Shoes point their toe along +x; the left and right shoe are mirror images about
the x-z plane (the toe cap sits towards the inner side: -y for the left shoe, +y for the right one). Books
lie flat, the spine along -y. Furniture (rack, shelf) is fixed-base and built with its origin at the bottom
centre of its footprint.
"""

from __future__ import annotations

from dexforge.assets.objects._procedural import register_procedural
from dexforge.assets.objects._spec import G, geom
from dexforge.assets.objects.base import ObjectInfo

PICK = ("grasp", "lift", "place", "push")

SHOE_SIZE = (0.26, 0.10, 0.09)
"""Shoe bounding box (m): length, width, height."""
RACK_SIZE = (0.30, 0.60, 0.12)
"""Shoe rack (m): depth, width, top-board height (the board the shoes stand on)."""
RACK_RAIL = 0.024
"""Height of the back rail above the board (m); the rack's bounding box is ``RACK_SIZE[2] + RACK_RAIL`` tall."""
SHELF_SIZE = (0.30, 0.56, 0.30)
"""Shelf (m): depth, width, wall height; open top and front, one board at :data:`SHELF_BOARD_Z`."""
SHELF_BOARD_Z = 0.10
"""Top face of the shelf board the books stand on (m above the table)."""
BOOKS = {"book_small": (0.15, 0.21, 0.02, 0.30), "book_medium": (0.17, 0.24, 0.03, 0.55),
         "book_large": (0.21, 0.28, 0.035, 0.85)}
"""Book id -> (width x, height y, thickness z, mass kg), lying flat."""
BOOK_FRICTION = {"book_small": 0.4}
"""Book id -> sliding friction of its cover where it is not the registry's 1.0, used in all its contacts (geom
priority): the small book is a glossy paperback. With the fingers' rubber 1.0 on both sides of a push, a
finger that sags while pushing the 2 cm book presses it into the table harder than it pushes it along
(measured: 130 N of contact, 8 mm of travel in 27 steps); the hardcovers keep 1.0 (at 0.4 an upright
book_medium slid and fell after release: book_reorient 1.00 -> 0.14)."""
SHOE_BOX_SIZE = (0.20, 0.32, 0.12)
"""Shoe box (m)."""


def _info(name: str, category: str, size, mass: float, description: str, tags=PICK, **kw) -> ObjectInfo:
    return ObjectInfo(id=f"iker/{name}", kind="everyday", category=category, size=tuple(size), mass=mass,
                      graspable=kw.pop("graspable", True), description=description, tags=tuple(tags),
                      source="procedural (dexforge, IKER scenes)", **kw)


def _shoe(side: str):
    sign = 1.0 if side == "left" else -1.0  # the inner side is -y for the left shoe

    def draw(spec, root, rgba):
        L, W, H = SHOE_SIZE
        geom(root, G.mjGEOM_BOX, (L / 2, W / 2, 0.012), (0, 0, 0.012), rgba=(0.15, 0.15, 0.15, 1), density=400)
        geom(root, G.mjGEOM_BOX, (0.075, W / 2 * 0.9, (H - 0.024) / 2), (-0.05, 0, 0.024 + (H - 0.024) / 2),
             rgba=rgba, density=250)
        geom(root, G.mjGEOM_BOX, (0.045, W / 2 * 0.8, 0.022), (0.07, 0, 0.046), rgba=rgba, density=250)
        geom(root, G.mjGEOM_CAPSULE, (0.02, 0.028), (0.105, -sign * 0.015, 0.035), rgba=rgba, density=250,
             quat=(0.7071068, 0.7071068, 0, 0))
        geom(root, G.mjGEOM_BOX, (0.02, 0.02, 0.003), (-0.06, 0, H - 0.003), rgba=(0.9, 0.9, 0.9, 1),
             role="visual")

    return draw


def _draw_rack(spec, root, rgba):
    D, W, H = RACK_SIZE
    geom(root, G.mjGEOM_BOX, (D / 2, W / 2, 0.01), (0, 0, H - 0.01), rgba=rgba)
    for sx in (-1, 1):
        for sy in (-1, 1):
            geom(root, G.mjGEOM_BOX, (0.015, 0.015, (H - 0.02) / 2), (sx * (D / 2 - 0.015),
                 sy * (W / 2 - 0.015), (H - 0.02) / 2), rgba=rgba)
    geom(root, G.mjGEOM_BOX, (0.012, W / 2, RACK_RAIL / 2), (D / 2 - 0.012, 0, H + RACK_RAIL / 2), rgba=rgba)


def _draw_shelf(spec, root, rgba):
    D, W, H = SHELF_SIZE
    z0 = SHELF_BOARD_Z
    geom(root, G.mjGEOM_BOX, (D / 2, W / 2, 0.01), (0, 0, z0 - 0.01), rgba=rgba)
    geom(root, G.mjGEOM_BOX, (0.01, W / 2, H / 2), (D / 2 - 0.01, 0, H / 2), rgba=rgba)
    for sy in (-1, 1):
        geom(root, G.mjGEOM_BOX, (D / 2, 0.01, H / 2), (0, sy * (W / 2 - 0.01), H / 2), rgba=rgba)
    geom(root, G.mjGEOM_BOX, (D / 2, W / 2 - 0.02, (z0 - 0.02) / 2), (0, 0, (z0 - 0.02) / 2), rgba=rgba)


def _book(dims, friction: float | None):
    x, y, z, _ = dims

    def draw(spec, root, rgba):
        cover = geom(root, G.mjGEOM_BOX, (x / 2, y / 2, z / 2), (0, 0, z / 2), rgba=rgba, density=700,
                     **({} if friction is None else {"friction": (friction, 0.005, 0.0001)}))
        if friction is not None:
            cover.priority = 1  # its friction, not the rubber fingertips' (1.0), sets every contact's
        geom(root, G.mjGEOM_BOX, (x / 2 - 0.003, 0.002, z / 2 - 0.002), (0, -y / 2 - 0.001, z / 2),
             rgba=(0.95, 0.95, 0.9, 1), role="visual")

    return draw


def _draw_shoe_box(spec, root, rgba):
    x, y, z = SHOE_BOX_SIZE
    geom(root, G.mjGEOM_BOX, (x / 2, y / 2, z / 2), (0, 0, z / 2), rgba=rgba, density=150)
    geom(root, G.mjGEOM_BOX, (x / 2 + 0.003, y / 2 + 0.003, 0.012), (0, 0, z - 0.012), rgba=(0.8, 0.8, 0.8, 1),
         role="visual")


for _side, _rgba in (("left", (0.75, 0.2, 0.15, 1)), ("right", (0.15, 0.3, 0.75, 1))):
    register_procedural(
        _info(f"shoe_{_side}", "shoe", SHOE_SIZE, 0.35,
              f"a {_side} sneaker, toe along +x; the {_side} shoe of a pair goes on the {_side} of the other"),
        _shoe(_side), _rgba)
register_procedural(
    _info("shoe_rack", "furniture", (*RACK_SIZE[:2], RACK_SIZE[2] + RACK_RAIL), 6.0, "a low shoe rack; shoes stand on its top board",
          tags=("place_on",), graspable=False, fixed_base=True), _draw_rack, (0.55, 0.4, 0.25, 1))
register_procedural(
    _info("shelf", "furniture", SHELF_SIZE, 8.0, "a small open bookshelf, opening towards -x, one board",
          tags=("place_on", "place_in"), graspable=False, fixed_base=True), _draw_shelf, (0.6, 0.5, 0.35, 1))
for (_name, _dims), _rgba in zip(BOOKS.items(), ((0.8, 0.2, 0.2, 1), (0.2, 0.45, 0.8, 1), (0.2, 0.6, 0.3, 1)),
                                 strict=True):
    _kind = "paperback" if _name in BOOK_FRICTION else "hardcover"
    register_procedural(_info(_name, "book", _dims[:3], _dims[3], f"a {_kind} book lying flat, spine along -y"),
                        _book(_dims, BOOK_FRICTION.get(_name)), _rgba)
register_procedural(_info("shoe_box", "container", SHOE_BOX_SIZE, 0.45, "a closed cardboard shoe box"),
                    _draw_shoe_box, (0.85, 0.6, 0.35, 1))
