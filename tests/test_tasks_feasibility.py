"""Kinematic feasibility in the refine loop (issue 11 item 6) and critic views framed to the objects (item 5).

The scene below is the one ``dexforge run "open the microwave door"`` produced: the microwave at the
table's side edge passes every physical check, yet the approach plan to its handle fails. The refine loop
must catch it and relocate the microwave before training.
"""

from __future__ import annotations

import numpy as np

from dexforge.fm import get_client
from dexforge.scene.io import parse_scene_dict
from dexforge.tasks.checks import run_checks
from dexforge.tasks.feasibility import FEASIBLE, check_feasibility, stage_targets
from dexforge.tasks.refine import refine_scene

STAGES = [
    {"name": "00_approach_microwave", "instruction": "approach the microwave door handle", "method": "motion_planning",
     "control_joint": "arm", "success": "palm at the handle",
     "target": {"object": "microwave", "handle": "door_hinge", "offset": [-0.06, -0.053, 0.0], "approach": "front"}},
    {"name": "01_grasp_microwave", "instruction": "grasp the door handle", "method": "RL", "control_joint": "hand",
     "success": "three fingertips touch the handle"},
    {"name": "02_open_microwave", "instruction": "open the microwave door", "method": "RL", "control_joint": "both",
     "success": "door_hinge at least 60% open"},
]


def _scene(pos, quat):
    return parse_scene_dict({
        "name": "open_microwave_door", "instruction": "open the microwave door", "robot": {"name": "ur10e_shadow"},
        "objects": [{"name": "microwave", "asset": "articulated/microwave", "pos": list(pos), "quat": list(quat),
                     "joint_state": {"door_hinge": 0.0}}],
        "stages": STAGES})


EDGE = _scene((0.1215, 0.5454, 0.0), (-0.93586, 0.0, 0.0, -0.35237))
"""The run's scene: 1.1 m of the table's 1.2 m width to the side, turned to face the robot."""


def test_stage_targets_kinds():
    stages = [
        {"name": "00_approach_apple", "method": "motion_planning", "target": {"object": "apple", "anchor": "top"}},
        {"name": "01_grasp_apple", "method": "RL"},
        {"name": "02_move_apple", "instruction": "move the apple above the bowl", "method": "motion_planning",
         "target": {"object": "bowl", "anchor": "top", "offset": [0, 0, 0.12]}},
        {"name": "03_release_apple", "method": "RL"},
        {"name": "04_approach_bowl", "method": "motion_planning", "target": {"object": "bowl"}},
    ]
    got = [(t["stage"], t["kind"], t["held"]) for t in stage_targets(stages)]
    assert got == [("00_approach_apple", "grasp", None), ("02_move_apple", "carry", "apple"),
                   ("04_approach_bowl", "pose", None)]


def test_edge_scene_passes_physics_but_not_feasibility():
    assert run_checks(EDGE, joint_requirements={"microwave": "closed"}).passed
    (chk,) = check_feasibility(EDGE, stage_targets(EDGE.stages))
    assert chk.name == FEASIBLE and chk.object == "microwave" and not chk.passed
    assert chk.data["stage"] == "00_approach_microwave" and chk.data["reason"] in ("no_plan", "ik_failed")
    assert "00_approach_microwave" in chk.message


def test_refine_loop_relocates_the_infeasible_object_before_training(tmp_path):
    res = refine_scene(get_client("heuristic"), EDGE, task_description="open the microwave door",
                       joint_requirements={"microwave": "closed"}, max_rounds=2, renders_dir=tmp_path / "renders", render_size=(96, 72),
                       stage_targets=lambda c: stage_targets(c.stages))
    first, last = res.rounds[0], res.rounds[-1]
    assert not first["passed"] and first["failed"] == ["feasible:microwave"]
    ops = {d["op"] for d in first["directives"]}
    assert ops and ops <= {"move_x", "move_y", "rotate_z"} and all(d["object"] == "microwave" for d in first["directives"])
    assert last["passed"] and not res.infeasible and res.to_dict()["feasibility_checked"]
    before, after = np.array(EDGE.objects[0].pos[:2]), np.array(res.config.objects[0].pos[:2])
    base = np.array(EDGE.robot.base_pos[:2])
    assert 0.01 < np.linalg.norm(after - before) < 0.3  # a nearby spot, not a new scene
    assert np.linalg.norm(after - base) <= 0.9 and after[0] > base[0]  # still in front, within the arm's ring
    # the relocated scene really is plannable
    assert all(c.passed for c in check_feasibility(res.config, stage_targets(res.config.stages)))
    # the report shows every round: its three views, the critique and the directives applied
    from dexforge.scene.io import save_scene
    from dexforge.tasks.report import generation_sections
    from dexforge.utils.io import atomic_write_json

    save_scene(res.config, tmp_path / "task.yaml")
    atomic_write_json(tmp_path / "refine.json", res.to_dict())
    secs = generation_sections(tmp_path)
    assert "open the microwave door" in secs[0].text
    rounds = [s for s in secs if s.title.startswith("Refine round")]
    assert len(rounds) == len(res.rounds) and all(len(s.images) == 3 for s in rounds)
    assert "feasible" in rounds[0].text and any(r["kind"] == "directive" for r in rounds[0].table)


def test_framed_views_show_every_object_inside_the_image():
    """A rotated cabinet at the table's corner was half outside two preset views; fitted views frame it."""
    import mujoco

    from dexforge.render.multiview import fit_camera_positions
    from dexforge.render.offscreen import RenderSettings, SceneRenderer
    from dexforge.scene.builder import build_scene

    cfg = parse_scene_dict({"name": "t", "robot": {"name": "ur10e_shadow"}, "objects": [
        {"name": "cabinet", "asset": "articulated/cabinet", "pos": [0.25, 0.45, 0.0],
         "quat": [0.924, 0, 0, 0.383]},
        {"name": "apple", "asset": "everyday/apple", "pos": [0.1, -0.3, 0.0]}]})
    built = build_scene(cfg)
    data = built.make_data()
    mujoco.mj_forward(built.model, data)
    w, h = 96, 72
    fitted = fit_camera_positions(built, data, width=w, height=h)
    assert set(fitted) == set(built.cameras)
    geoms = {n: [int(g) for g in o.geom_ids] for n, o in built.objects.items()}
    cut_before = 0
    with SceneRenderer(built.model, RenderSettings(width=w, height=h)) as r:
        for cam in built.cameras:
            cid = mujoco.mj_name2id(built.model, mujoco.mjtObj.mjOBJ_CAMERA, cam)
            seg0 = r.segmentation(data, cam)
            border0 = np.concatenate([seg0[0], seg0[-1], seg0[:, 0], seg0[:, -1]])
            cut_before += int(np.isin(border0, geoms["cabinet"]).any())
            fwd0 = -data.cam_xmat[cid].reshape(3, 3)[:, 2].copy()
            saved = data.cam_xpos.copy()
            data.cam_xpos[cid] = fitted[cam]
            seg = r.segmentation(data, cam)
            data.cam_xpos[:] = saved
            border = np.concatenate([seg[0], seg[-1], seg[:, 0], seg[:, -1]])
            for name, g in geoms.items():
                assert np.isin(seg, g).sum() > 0, (cam, name)   # every object is seen ...
                assert not np.isin(border, g).any(), (cam, name)  # ... and none is cut by the frame
            assert np.allclose(-data.cam_xmat[cid].reshape(3, 3)[:, 2], fwd0)  # orientation kept
    assert cut_before >= 2  # the preset views did cut the cabinet (what the issue saw)
