"""Grasp candidates (hand pose in the tool frame, grasp package convention) map exactly onto franka_leap."""

from __future__ import annotations

import mujoco
import numpy as np

from dexforge.recipes.codex_clearance import grasp_clearance, palm_offset
from dexforge.recipes.codex_tasks import TASKS, scene_dict
from dexforge.scene.builder import build_scene
from dexforge.scene.io import parse_scene_dict
from dexforge.utils.quat import quat_conj, quat_mul, quat_rotate


def test_hand_pose_in_tool_frame_reproduces_the_pads_in_the_scene():
    from dexforge.grasp.hand import hand_object

    b = build_scene(parse_scene_dict(scene_dict(TASKS["illuminate_toy"])))
    d = b.make_data()
    obj = b.object("tool")
    tp, tq = d.xpos[obj.body_id].copy(), d.xquat[obj.body_id].copy()
    base = b.model.body("robot/leap_base").id
    # a candidate: the hand's current base pose moved 3 cm down, in the tool frame, with the home joints
    hand_pos = quat_rotate(quat_conj(tq), d.xpos[base] - tp) + np.array([0.0, 0.0, -0.03])
    hand_quat = quat_mul(quat_conj(tq), d.xquat[base])
    hand_adr = [b.model.jnt_qposadr[b.model.joint(f"robot/{j}").id] for j in
                ("if_mcp", "if_rot", "if_pip", "if_dip", "mf_mcp", "mf_rot", "mf_pip", "mf_dip", "rf_mcp", "rf_rot",
                 "rf_pip", "rf_dip", "th_cmc", "th_axl", "th_mcp", "th_ipl")]
    joints = d.qpos[hand_adr].copy() + 0.1
    err, pen = grasp_clearance(b, "tool", hand_pos, hand_quat, joints)
    assert err < 1e-3 and pen == 0.0
    # the same candidate in the grasp package's hand + tool model: pads at the same tool-frame positions
    h = hand_object("functional/flashlight")
    h.data.qpos[h.free_qadr : h.free_qadr + 3] = hand_pos
    h.data.qpos[h.free_qadr + 3 : h.free_qadr + 7] = hand_quat
    h.data.qpos[h.joint_qadr] = joints
    mujoco.mj_forward(h.model, h.data)
    pads_grasp = h.data.geom_xpos[h.pad_geom]  # [4, 3] thumb, index, middle, ring
    # scene: solve the arm the way grasp_clearance does and read the pads
    from dexforge.control.ik import solve_pose
    from dexforge.sim.layout import layout_from_built

    rel_p, rel_q = palm_offset(b)
    pq = quat_mul(tq, quat_mul(hand_quat, rel_q))
    pp = tp + quat_rotate(tq, hand_pos + quat_rotate(hand_quat, rel_p))
    q = solve_pose(b.model, layout_from_built(b), d.qpos.copy(), pp, pq)
    q[hand_adr] = joints
    d.qpos[:] = q
    mujoco.mj_forward(b.model, d)
    pads_scene = np.array([d.geom_xpos[b.model.geom(f"robot/{p}_pad").id] for p in ("th", "if", "mf", "rf")]) - tp
    assert np.abs(pads_scene - pads_grasp).max() < 1e-3


def test_a_grasp_below_the_table_is_flagged():
    b = build_scene(parse_scene_dict(scene_dict(TASKS["spray_plant"])))
    d = b.make_data()
    base = b.model.body("robot/leap_base").id
    obj = b.object("tool")
    hand_pos = d.xpos[base] - d.xpos[obj.body_id]
    hand_pos[2] = -0.02  # hand base 2 cm under the table top, where the arm cannot follow without contact
    err, pen = grasp_clearance(b, "tool", hand_pos, d.xquat[base], np.zeros(16))
    assert err > 0.005 or pen > 0.002
