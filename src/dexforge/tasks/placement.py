"""A placement solver: reachable, non-overlapping, supported poses for a task's objects.

Rules (GenDexHand's scene-configuration prompt): every object within 0.8 m of the robot base and in
front of it, on the table top (or the floor for floor-standing furniture), minimum clearances of
0.05 m between small objects and 0.1 m around large ones, containers and bottles upright, articulated
objects facing the robot. Footprints are circles (half the footprint diagonal), so any yaw is safe.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CLEARANCE_SMALL_M = 0.05
CLEARANCE_LARGE_M = 0.10
LARGE_EXTENT_M = 0.25
RING_MIN_M = 0.30
"""Closest distance (m) from the robot base to an object's centre."""
FREE_MIN_M = 0.40
"""Closest distance (m) from the base at which a free object is admissible (candidates are still drawn from
``RING_MIN_M``, so scenes whose objects were already this far keep their poses): a block 0.38 m from the
``ur10e_shadow`` base could not be pushed away from the robot (the palm behind it was out of reach: push 0/8)
and an orange 0.37 m away could not be approached from the top (approach 0/8)."""
RING_MAX_M = 0.70
"""Farthest distance (m) from the base to an object's centre (the reach limit is 0.8 m)."""
MAX_BEARING_DEG = 60.0
"""Largest angle between the robot's forward axis and the direction to an object."""
TABLE_MARGIN_M = 0.03
FIXED_RING_M = (0.45, 0.85)
"""Centre distance range for fixed-base furniture (its front face is ~half its depth closer)."""
FLOOR_HEIGHT_M = 0.6
"""Fixed-base objects taller than this stand on the floor instead of the table."""


@dataclass
class Footprint:
    """A placed (or to-be-placed) object's disc on the support plane."""

    name: str
    xy: np.ndarray  # [2]
    radius: float
    large: bool
    height: float = 0.0
    half: np.ndarray | None = None
    """[2] half extents of the world-aligned footprint box (None: the disc's)."""
    fixed: bool = False
    """Fixed-base furniture: may overhang the table edge (only its centre must be over the table) and
    may stand farther away (its handle, on the front face, is what must be reachable)."""

    def box_half(self) -> np.ndarray:
        return self.half if self.half is not None else np.array([self.radius, self.radius])

    def moved(self, xy) -> Footprint:
        return Footprint(self.name, np.asarray(xy, dtype=float), self.radius, self.large, self.height, self.half,
                         self.fixed)

    def clearance(self, other: Footprint) -> float:
        big = self.large or other.large
        return CLEARANCE_LARGE_M if big else CLEARANCE_SMALL_M


def footprint_radius(size, scale: float = 1.0) -> float:
    return 0.5 * math.hypot(size[0], size[1]) * scale


def is_large(size, scale: float = 1.0) -> bool:
    return max(size) * scale > LARGE_EXTENT_M


@dataclass
class Workspace:
    """Where objects may go: robot base, its forward direction, the table rectangle, keep-out boxes."""

    base: np.ndarray  # [3]
    forward_yaw: float
    table_center: np.ndarray  # [2]
    table_half: np.ndarray  # [2]
    top_z: float
    keepout: list[np.ndarray]  # each [6] world AABB (robot links low over the table)

    @classmethod
    def from_context(cls, robot: dict, table: dict) -> Workspace:
        q = robot.get("base_quat", [1, 0, 0, 0])
        yaw = math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))
        return cls(
            base=np.asarray(robot.get("base_pos", [-0.5, 0, 0]), dtype=float),
            forward_yaw=yaw,
            table_center=np.asarray(table.get("center", [0, 0]), dtype=float),
            table_half=np.asarray(table.get("size", [2.418, 1.209]), dtype=float) / 2,
            top_z=float(table.get("top_z", 0.0)),
            keepout=[np.asarray(b, dtype=float) for b in robot.get("keepout", [])],
        )

    def polar(self, dist: float, bearing_deg: float) -> np.ndarray:
        a = self.forward_yaw + math.radians(bearing_deg)
        return self.base[:2] + dist * np.array([math.cos(a), math.sin(a)])

    def bearing_deg(self, xy) -> float:
        v = np.asarray(xy) - self.base[:2]
        a = math.atan2(v[1], v[0]) - self.forward_yaw
        return math.degrees((a + math.pi) % (2 * math.pi) - math.pi)

    def admissible(self, fp: Footprint, on_table: bool = True) -> bool:
        d = float(np.linalg.norm(fp.xy - self.base[:2]))
        lo, hi = FIXED_RING_M if fp.fixed else (FREE_MIN_M, RING_MAX_M)
        if not lo <= d <= hi or abs(self.bearing_deg(fp.xy)) > MAX_BEARING_DEG:
            return False
        half = fp.box_half()
        slack = np.full(2, 0.05) if fp.fixed else half + TABLE_MARGIN_M
        inside = np.all(np.abs(fp.xy - self.table_center) <= self.table_half - slack)
        if on_table and not inside:
            return False
        for box in self.keepout:
            if box[2] > self.top_z + fp.height + 0.02:
                continue  # the link passes above this object
            gap = np.maximum(np.maximum(box[:2] - (fp.xy + half), (fp.xy - half) - box[3:5]), 0.0)
            if float(np.hypot(*gap)) < CLEARANCE_SMALL_M:
                return False
        return True


def footprint_gap(a: Footprint, b: Footprint) -> float:
    """Horizontal gap (m) between two footprints: boxes when either has a box, else discs."""
    if a.half is None and b.half is None:
        return float(np.linalg.norm(a.xy - b.xy)) - a.radius - b.radius
    d = np.abs(a.xy - b.xy) - (a.box_half() + b.box_half())
    return float(np.hypot(*np.maximum(d, 0.0))) if np.any(d > 0) else float(d.max())


def clear_of(fp: Footprint, placed: list[Footprint]) -> bool:
    return all(footprint_gap(fp, o) >= fp.clearance(o) for o in placed)


def find_spot(
    fp: Footprint,
    ws: Workspace,
    placed: list[Footprint],
    rng: np.random.Generator,
    *,
    near: np.ndarray | None = None,
    near_radius: float = 0.3,
    on_table: bool = True,
    tries: int = 400,
) -> np.ndarray | None:
    """A free xy for ``fp``: random admissible candidates, the ones closest to ``near`` preferred."""
    best, best_cost = None, math.inf
    for _ in range(tries):
        if near is not None and rng.random() < 0.7:
            r = near_radius * math.sqrt(rng.random())
            a = rng.uniform(0, 2 * math.pi)
            xy = near + r * np.array([math.cos(a), math.sin(a)])
        else:
            d = math.sqrt(rng.uniform(RING_MIN_M**2, RING_MAX_M**2))
            xy = ws.polar(d, rng.uniform(-MAX_BEARING_DEG, MAX_BEARING_DEG))
        cand = fp.moved(xy)
        if not ws.admissible(cand, on_table) or not clear_of(cand, placed):
            continue
        cost = 0.0 if near is None else float(np.linalg.norm(xy - near))
        if near is None:
            return xy
        if cost < best_cost:
            best, best_cost = xy, cost
    return best


def nearest_free_spot(fp: Footprint, ws: Workspace, placed: list[Footprint], *, on_table: bool = True,
                      step: float = 0.02) -> np.ndarray | None:
    """The admissible, clear xy closest to ``fp.xy`` (grid over the reachable ring around the base)."""
    if ws.admissible(fp, on_table) and clear_of(fp, placed):
        return fp.xy.copy()
    r = FIXED_RING_M[1] if fp.fixed else RING_MAX_M
    g = np.arange(-r, r + 1e-9, step)
    grid = ws.base[:2] + np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)  # [K, 2]
    order = np.argsort(np.linalg.norm(grid - fp.xy, axis=1))
    for k in order:
        cand = fp.moved(grid[k])
        if ws.admissible(cand, on_table) and clear_of(cand, placed):
            return grid[k].copy()
    return None


def rotated_half(size, yaw: float, scale: float = 1.0) -> np.ndarray:
    """[2] half extents of the world-aligned box around a (size x, size y) rectangle turned by yaw."""
    c, s_ = abs(math.cos(yaw)), abs(math.sin(yaw))
    hx, hy = size[0] * scale / 2, size[1] * scale / 2
    return np.array([c * hx + s_ * hy, s_ * hx + c * hy])


def yaw_quat(yaw: float) -> list[float]:
    return [round(math.cos(yaw / 2), 6), 0.0, 0.0, round(math.sin(yaw / 2), 6)]


def facing_yaw(ws: Workspace, xy: np.ndarray, front_yaw_at_identity: float = math.pi) -> float:
    """Yaw that turns an object whose front points along ``front_yaw_at_identity`` toward the robot base."""
    v = ws.base[:2] - xy
    return math.atan2(v[1], v[0]) - front_yaw_at_identity
