"""Push: the fingertip sweep's waypoints, the rim-relative success, and the table clearance of top-down
grasp poses on small free objects (unit level, one small sim, no training)."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def sim():
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    cfg = SceneConfig(robot={"name": "ur10e_shadow"}, objects=[
        {"name": "block", "asset": "everyday/block", "pos": [0.0, 0.15, 0.0]},
        {"name": "plate", "asset": "everyday/plate", "pos": [0.15, -0.05, 0.0]}])
    return BatchSim.from_scene(cfg, 2, nthread=1)


def test_sweep_goes_behind_the_object_then_straight_toward_the_rim(sim):
    from dexforge.actions.goals import object_box
    from dexforge.actions.push import RIM_GAP, _rim_point
    from dexforge.control.primitives import Sweep
    from dexforge.rewards.stage_info import StageFacts

    f = StageFacts(action="push", object="block", dest="plate", object_size=[0.05, 0.05, 0.05],
                   dest_size=[0.24, 0.24, 0.022])
    box = object_box("block")
    stop = _rim_point(box, lambda s: s.object_pos("plate"), f)
    sweep = Sweep(sim, box, stop, gap=0.03, clearance=0.08)
    sweep.reset(np.arange(2))
    centre, ext = box(sim)
    assert np.allclose(ext[0], [0.05, 0.05, 0.05], atol=2e-3)
    d = sim.object_pos("plate")[0] - centre[0]
    d[2] = 0.0
    dh = d / np.linalg.norm(d)
    above, behind, end = sweep.way[0]
    assert np.isclose(above[2] - behind[2], 0.08) and np.allclose(above[:2], behind[:2])
    push = end - behind
    assert np.isclose(push[2], 0.0) and np.allclose(push / np.linalg.norm(push), dh, atol=1e-6)
    # the object's centre is carried to the rim point (plate radius + block half + gap), plus the finger gap
    to_rim = np.linalg.norm(d) - (0.12 + 0.025 + RIM_GAP)
    assert np.isclose(np.linalg.norm(push), to_rim + 0.03, atol=1e-6)
    assert np.allclose(stop(sim)[0, :2], (centre[0] + dh * to_rim)[:2], atol=1e-6)
    tg = sweep.targets()
    assert tg.shape == (2, sim.layout.num_joints) and np.all(np.isfinite(tg))


def test_push_success_counts_from_the_destination_rim():
    from dexforge.actions import codegen
    from dexforge.rewards.stage_info import StageFacts

    src = codegen.render_success(StageFacts(action="push", object="block", dest="plate", distance=0.1,
                                            dest_size=[0.24, 0.24, 0.022]))
    assert "ok = dxy < 0.2200" in src
    free = codegen.render_success(StageFacts(action="push", object="block", distance=0.1))
    assert "ok = dxy < 0.1000\n" in free and "0.12, 0.0, 0.0" in free  # no destination: 12 cm forward


def test_top_down_grasp_pose_keeps_the_palm_clear_of_the_table(sim):
    from dexforge.control.primitives import FREE_MIN_PALM_Z, grasp_pose

    pos, _ = grasp_pose(sim, 0, {"object": "block", "anchor": "top", "approach": "top"})
    assert np.isclose(pos[2], FREE_MIN_PALM_Z)  # a 5 cm block: raised from ~4 cm
    pre, _ = grasp_pose(sim, 0, {"object": "block", "anchor": "top", "approach": "top"}, standoff=0.08)
    assert np.isclose(pre[2], FREE_MIN_PALM_Z + 0.08)
