"""Feasibility of a grasp checked in MuJoCo on the real collision geometry, independent of the optimizer's
point-probe model: each finger's pad *capsule* must touch the object (``mj_geomDistance`` at most
``contact_tol``; a capsule end may sink into a convex surface, bounded by the depth check) and no hand geom may penetrate the object deeper than ``penetration_margin``
(``mj_collision`` contact depths), with the hand placed at q next to the object at rest."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dexforge.grasp.hand import HandObject


@dataclass(frozen=True)
class Verification:
    ok: bool
    pad_distance: np.ndarray
    """Pad capsule to object signed distance per finger [4], m (FINGER_ORDER)."""
    max_penetration: float
    """Deepest hand/object penetration, m (>= 0)."""
    contacts: int
    """Hand/object contacts MuJoCo reports at zero margin."""


def verify_in_mujoco(h: HandObject, q: np.ndarray, *, contact_tol: float, penetration_margin: float) -> Verification:
    """q [23]: hand position [3], quaternion [4], 16 joints (``leap.HAND_JOINTS`` order)."""
    m = h.model
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    d.qpos[h.free_qadr:h.free_qadr + 7] = q[:7]
    d.qpos[h.joint_qadr] = q[7:]
    saved = m.geom_margin[h.hand_geoms].copy()
    m.geom_margin[h.hand_geoms] = 0.0
    try:
        mujoco.mj_forward(m, d)
    finally:
        m.geom_margin[h.hand_geoms] = saved
    ft = np.zeros(6)
    pad = np.array([min(mujoco.mj_geomDistance(m, d, int(g), int(o), 0.1, ft) for o in h.object_geoms)
                    for g in h.pad_geom])  # [4]
    depth, n = 0.0, 0
    for i in range(d.ncon):
        c = d.contact[i]
        if h.geom_is_hand[c.geom1] != h.geom_is_hand[c.geom2]:
            n += 1
            depth = max(depth, -float(c.dist))
    # a pad touches when its capsule is within contact_tol of the surface or inside it (depth bounded below)
    ok = bool(np.all(pad <= contact_tol + 1e-4) and depth <= penetration_margin + 1e-4)
    return Verification(ok=ok, pad_distance=pad, max_penetration=depth, contacts=n)


__all__ = ["Verification", "verify_in_mujoco"]
