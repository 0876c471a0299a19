"""Where a CoDex grasp candidate puts the arm and hand at the tool's initial pose: the palm offset of the
candidates' frame, the IK position error and the robot-table penetration (``grasp_clearance``), and the IK
that leaves a world unchanged when it has no solution (``solve_or_stay``)."""

from __future__ import annotations

import mujoco
import numpy as np

from dexforge.utils.quat import quat_conj, quat_mul, quat_rotate


def palm_offset(built) -> tuple[np.ndarray, np.ndarray]:
    """Palm site pose in the ``leap_base`` frame (what grasp candidates' hand poses are given in)."""
    m = built.model
    d = built.make_data()
    b = m.body(f"{built.robot.prefix}leap_base").id
    s = built.robot.palm_site_id
    rb = d.xmat[b].reshape(3, 3)
    rel_pos = rb.T @ (d.site_xpos[s] - d.xpos[b])
    q_site = np.zeros(4)
    mujoco.mju_mat2Quat(q_site, d.site_xmat[s])
    return rel_pos, quat_mul(quat_conj(d.xquat[b]), q_site)


def grasp_clearance(built, tool: str, hand_pos, hand_quat, joints, pregrasp_fraction: float = 0.4
                    ) -> tuple[float, float]:
    """(IK position error m, deepest robot-table / robot-floor penetration m) of a grasp at the tool's initial
    pose: the arm solved to the grasp palm pose, the hand at the grasp joints and at the pre-grasp joints
    (``joints * pregrasp_fraction``: the posture the hand approaches in). Candidates come from an optimization
    that sees only the hand and the tool, so this is where the table is checked."""
    from dexforge.sim.layout import layout_from_built

    m = built.model
    d = built.make_data()
    lay = layout_from_built(built)
    obj = built.object(tool)
    tp, tq = d.xpos[obj.body_id].copy(), d.xquat[obj.body_id].copy()
    rel_p, rel_q = palm_offset(built)
    hq = np.asarray(hand_quat, float)
    pq = quat_mul(tq, quat_mul(hq, rel_q))
    pp = tp + quat_rotate(tq, np.asarray(hand_pos, float) + quat_rotate(hq, rel_p))
    q = solve_or_stay(m, lay, d.qpos.copy(), pp, pq)
    hand = lay.qpos_adr[np.asarray(lay.groups["hand"])]
    robot = set(built.robot.geom_ids.tolist())
    static = {built.table_geom_id, built.floor_geom_id}
    pen, err = 0.0, 0.0
    for js in (np.asarray(joints, float), pregrasp_fraction * np.asarray(joints, float)):
        q[hand] = js
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        err = float(np.linalg.norm(d.site_xpos[built.robot.palm_site_id] - pp))
        for i in range(d.ncon):
            c = d.contact[i]
            pair = {int(c.geom1), int(c.geom2)}
            if pair & static and pair & robot:
                pen = max(pen, -float(c.dist))
    return err, pen


def solve_or_stay(model, layout, qpos: np.ndarray, pos, quat) -> np.ndarray:
    """``solve_pose``, or ``qpos`` unchanged when its QP has no solution (the world then fails the criteria)."""
    from dexforge.control.ik import solve_pose

    try:
        return solve_pose(model, layout, qpos, pos, quat)
    except Exception as exc:  # noqa: BLE001 - mink.NoSolutionFound (mink is an optional extra)
        if type(exc).__name__ != "NoSolutionFound":
            raise
        return np.asarray(qpos, float).copy()
