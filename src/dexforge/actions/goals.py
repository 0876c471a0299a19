"""Where a stage's hand goes, per world: the palm goal of a stage (``target_pos/quat`` of the generated code),
the point the hand works on, and the destination of a carried object. Shared by the action modules.

Approach stages before a grasp end at the **grasp pose** (:func:`~dexforge.control.grasp_pose.grasp_pose`:
fingers around the object or handle), not at the decomposer's pre-grasp point; carry stages (an action with
``carries`` and a target) end with the held object at the target point (palm goal = palm + target - object).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dexforge.control import primitives as P

STANDOFF = 0.08
"""Metres between the collision-checked pre-grasp pose and the grasp pose (along the palm normal)."""
CARRY_LIFT = 0.12
"""Metres a carry stage lifts the held object before moving it."""
CARRY_SPEED = 0.3
"""Peak arm joint speed (rad/s) while a free object is carried (lift and move segments)."""
FREE_SQUEEZE = 0.1
"""Radians the closed-ish finger joints move further while a free object is lifted or carried (continuing
the closing synergy instead made the thumb slide off the bottle during the lift, docs/policy.md)."""


def goal_kind(rs) -> str:
    """``none`` (no target), ``grasp`` (approach before a grasp), ``carry`` or ``pose``."""
    from dexforge.actions import get_action

    a = rs.facts.action
    if not rs.target:
        return "none"
    if a == "approach":
        return "grasp" if getattr(rs, "pregrasp", True) else "pose"
    if get_action(a).carries and rs.facts.object and rs.facts.object != rs.target.get("object"):
        return "carry"
    return "pose"


def grasp_target(rs) -> dict:
    """The stage target with the stage joint's handle (articulated objects)."""
    tgt = dict(rs.target)
    if rs.facts.joint is not None and "handle" not in tgt:
        tgt["handle"] = rs.facts.joint
    return tgt


def stage_goal(sim, world: int, rs) -> tuple[np.ndarray, np.ndarray]:
    """Palm goal (pos [3], quat [4]) of stage ``rs`` in ``world`` from the world's current state."""
    from dexforge.control.targets import resolve_target_pose

    kind = goal_kind(rs)
    if kind == "grasp":
        return P.grasp_pose(sim, world, grasp_target(rs))
    if kind == "carry":
        point, _ = resolve_target_pose(sim.scene, sim.world_data(world), rs.target)
        obj = sim.object_pos(rs.facts.object)[world]
        return sim.palm_pos[world] + point - obj, sim.palm_quat[world].copy()
    return resolve_target_pose(sim.scene, sim.world_data(world), rs.target)


def stage_goals(sim, ids: np.ndarray, rs) -> tuple[np.ndarray, np.ndarray]:
    """:func:`stage_goal` of worlds ``ids`` (pos [K, 3], quat [K, 4])."""
    pos, quat = np.zeros((len(ids), 3)), np.zeros((len(ids), 4))
    for j, w in enumerate(ids):
        pos[j], quat[j] = stage_goal(sim, int(w), rs)
    return pos, quat


def object_point(facts) -> Callable[[object], np.ndarray]:
    """``sim -> [N, 3]``: the point the hand works on (functional site, handle or object centre)."""
    from dexforge.actions import get_action

    o = facts.object
    site = get_action(facts.action).anchor_site
    if site is not None:
        return lambda sim: sim.site_pos(o, site)
    if facts.joint is not None:
        return lambda sim: sim.handle_pos(o, facts.joint)
    zoff = 0.5 * facts.object_size[2] if facts.object_size else 0.03
    return lambda sim: sim.object_pos(o) + np.array([0.0, 0.0, zoff])


def dest_point(rs, f, default_offset=(0.12, 0.0, 0.0)) -> Callable[[object], np.ndarray]:
    """``sim -> [N, 3]``: where a moved object should go (stage target, destination object or an offset)."""
    from dexforge.control.targets import resolve_target_pose

    if rs is not None and rs.target:
        tgt = rs.target
        return lambda s: np.stack([resolve_target_pose(s.scene, s.world_data(w), tgt)[0] for w in range(s.num_envs)])
    if f.dest is not None:
        return lambda s: s.object_pos(f.dest)
    off = np.asarray(default_offset, dtype=float)
    return lambda s: s.object_pos(f.object) + off


def horizontal_offset(dest: Callable, obj: str) -> Callable[[object], np.ndarray]:
    """``sim -> [N, 3]``: destination minus the object's position, with z zeroed."""

    def offset(s):
        d = dest(s) - s.object_pos(obj)
        d[:, 2] = 0.0
        return d

    return offset


def object_box(name: str) -> Callable[[object], tuple[np.ndarray, np.ndarray]]:
    """``sim -> (centre [N, 3], extents [N, 3])``: the world-aligned bounding box of object ``name`` per world."""
    from dexforge.control.targets import geoms_aabb

    def box(sim):
        geoms = sim.layout.objects[name].geom_ids
        lo_hi = [geoms_aabb(sim.model, sim.world_data(w), geoms) for w in range(sim.num_envs)]
        lo = np.stack([b[0] for b in lo_hi])
        hi = np.stack([b[1] for b in lo_hi])
        return (lo + hi) / 2, hi - lo

    return box
