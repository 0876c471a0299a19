"""pour on franka_leap: the thumb-up side grasp of the standing water bottle puts the thumb on the bottle, not over
its top (issue 11: the grasp knocked the bottle over, 0/16 prior alone; now the prior chain runs 16/16)."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def bottle_sim():
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    cfg = SceneConfig(robot={"name": "franka_leap"}, objects=[
        {"name": "water_bottle", "asset": "everyday/water_bottle", "pos": [0.03, -0.12, 0.0]}])
    return BatchSim.from_scene(cfg, 1, nthread=1)


def _open_hand_tips(sim, pos, quat):
    """Fingertips [F, 3] (thumb first) of the open initial posture with the palm site at (pos, quat)."""
    from dexforge.control.grasp_pose import _initial_palm_frame
    from dexforge.utils.quat import quat_to_mat

    d, rot0 = _initial_palm_frame(sim)
    local = (d.site_xpos[sim.layout.fingertip_site_ids] - d.site_xpos[sim.layout.palm_site_id]) @ rot0  # [F, 3]
    return pos + local @ quat_to_mat(quat).T


def test_the_thumb_up_side_grasp_puts_the_thumb_at_the_bottle(bottle_sim, monkeypatch):
    import dexforge.control.grasp_pose as G

    sim = bottle_sim
    target = {"object": "water_bottle", "anchor": "center", "approach": "side"}
    axis = sim.object_pos("water_bottle")[0, :2]
    pos, quat = G.grasp_pose(sim, 0, target)
    thumb = _open_hand_tips(sim, pos, quat)[0]
    # the open thumb tip is within 1.5 cm of the bottle's surface (radius 3.25 cm): closing, it reaches it
    assert np.linalg.norm(thumb[:2] - axis) < 0.0325 + 0.015
    # the plain free-object constants (reach 0.4, shift 3 cm) left it 14 cm from the axis (grasp 0/16)
    monkeypatch.setattr(G, "SIDE_UP_REACH", G.FREE_REACH)
    monkeypatch.setattr(G, "SIDE_UP_THUMB_SHIFT", G.FREE_THUMB_SHIFT)
    pos2, quat2 = G.grasp_pose(sim, 0, target)
    assert np.linalg.norm(_open_hand_tips(sim, pos2, quat2)[0][:2] - axis) > 0.12
    assert np.allclose(quat, quat2)  # same frame: only the palm's place changed


def test_top_grasps_keep_the_free_object_constants(bottle_sim):
    import dexforge.control.grasp_pose as G
    from dexforge.utils.quat import quat_to_mat

    sim = bottle_sim
    fdir, flen = G.finger_frame(sim)
    pos, quat = G.grasp_pose(sim, 0, {"object": "water_bottle", "anchor": "top", "approach": "top"})
    rot = quat_to_mat(quat)
    assert rot[2, 2] < -0.7  # palm down: not the turned side grasp
    centre = sim.object_pos("water_bottle")[0] + np.array([0.0, 0.0, 0.105])
    f = rot @ fdir
    along = (centre - pos) @ f  # FREE_REACH of a finger along the fingers, plus the thumb shift's share (palm -x)
    assert along == pytest.approx(G.FREE_REACH * flen + G.FREE_THUMB_SHIFT * float(rot[:, 0] @ f), abs=0.005)
