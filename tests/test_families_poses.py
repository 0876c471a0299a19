"""Issue 11 families on ``franka_leap``: palm variants for low front poses, drawer handles grasped from above,
the end of a drawer's pull checked for reach, and the carry target of "store X in the drawer" over the open
drawer (not the chest's top).

The scenes are the ones ``dexforge generate --robot franka_leap`` wrote for "open the drawer": at the near
spot (0.70 m from the base) the handle approach is feasible but the pulled-out handle is not reachable with
the approach's palm orientation (the pull stalled at 45 % open, 60 % needed); 0.18 m farther every check passes.
"""

from __future__ import annotations

import numpy as np
import pytest

from dexforge.control.targets import POSE_FAMILY, pose_variant, resolve_target_pose
from dexforge.scene.io import parse_scene_dict
from dexforge.tasks.feasibility import (
    FEASIBLE,
    apply_pose_variants,
    check_feasibility,
    pose_variants,
    stage_targets,
)

DRAWER_QUAT = [0.9710810626051125, 0.0, 0.0, -0.2387500153920946]
NEAR = [0.1244, -0.3268, 0.0]
FAR = [0.2834, -0.4098, 0.0]
OPEN_STAGES = [
    {"name": "00_approach_drawer", "instruction": "approach the drawer sliding front handle",
     "method": "motion_planning", "control_joint": "arm", "success": "palm near the handle",
     "target": {"object": "drawer", "handle": "drawer_slide", "offset": [-0.071, 0.037, 0.0], "approach": "front"}},
    {"name": "01_grasp_drawer", "instruction": "grasp the sliding front handle", "method": "RL",
     "control_joint": "hand", "success": "at least three fingertips touch the drawer handle"},
    {"name": "02_pull_drawer", "instruction": "pull the drawer sliding front", "method": "RL",
     "control_joint": "arm_two_finger", "success": "drawer_slide of the drawer is at least 60% open"},
]


def _scene(pos, robot="franka_leap", q=0.0, stages=OPEN_STAGES, extra=()):
    return parse_scene_dict({
        "name": "open_drawer", "instruction": "open the drawer", "robot": {"name": robot},
        "objects": [{"name": "drawer", "asset": "articulated/drawer", "pos": list(pos), "quat": DRAWER_QUAT,
                     "joint_state": {"drawer_slide": q}}, *extra],
        "stages": stages})


def _sim(cfg):
    from dexforge.scene.config import RandomizationConfig
    from dexforge.sim import BatchSim

    sim = BatchSim.from_scene(cfg, 1, randomization=RandomizationConfig())
    sim.reset()
    return sim


# ------------------------------------------------------------------------------------------- palm variants


@pytest.mark.parametrize("yaw,pitch", [(0.0, 0.35), (np.pi / 2, 0.0), (-np.pi / 2, 0.35), (np.pi, 0.7)])
def test_pose_variant_rolls_about_the_normal_then_tips_it_down(yaw, pitch):
    fwd = np.array([np.cos(0.4), np.sin(0.4), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    base = np.stack([up, np.cross(fwd, up), fwd], axis=1)  # palm x up, normal (z) forward
    rot = pose_variant(base, yaw, pitch)
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    # the normal tips down by exactly `pitch` and keeps its bearing; yaw alone leaves the normal where it was
    np.testing.assert_allclose(rot[:, 2], np.cos(pitch) * fwd - np.sin(pitch) * up, atol=1e-12)
    np.testing.assert_allclose(pose_variant(base, yaw, 0.0)[:, 2], fwd, atol=1e-12)
    ang = np.arctan2(np.cross(base[:, 0], pose_variant(base, yaw, 0.0)[:, 0]) @ fwd, base[:, 0] @ pose_variant(base, yaw, 0.0)[:, 0])
    assert ang == pytest.approx(np.arctan2(np.sin(yaw), np.cos(yaw)))


def test_pose_family_starts_with_the_plain_frame_and_has_no_duplicates():
    assert POSE_FAMILY[0] == (0.0, 0.0)
    assert len(set(POSE_FAMILY)) == len(POSE_FAMILY)


def test_target_yaw_and_pitch_keys_turn_the_resolved_palm():
    from dexforge.scene.builder import build_scene
    from dexforge.utils.quat import quat_to_mat

    cfg = _scene(FAR)
    built = build_scene(cfg)
    sim = _sim(cfg)
    data = sim.world_data(0)
    tgt = {"object": "drawer", "handle": "drawer_slide", "approach": "front"}
    p0, q0 = resolve_target_pose(built, data, tgt)
    p1, q1 = resolve_target_pose(built, data, {**tgt, "yaw": 0.3, "pitch": 0.5})
    np.testing.assert_allclose(p0, p1)
    np.testing.assert_allclose(quat_to_mat(q1), pose_variant(quat_to_mat(q0), 0.3, 0.5), atol=1e-9)


# ------------------------------------------------------------------------------------- drawer handle grasp


@pytest.mark.parametrize("robot", ["franka_leap", "ur10e_shadow"])
def test_drawer_handle_grasp_points_the_fingers_down_across_the_bar(robot):
    """LEAP fingers run along the palm x axis, Shadow's along palm y: on both the fingers point down across the
    horizontal bar, the palm above it (the old rule put the LEAP palm 10 cm under the handle, 3 cm above the
    table, and laid Shadow's fingers along the bar)."""
    from dexforge.control.primitives import finger_frame, grasp_pose
    from dexforge.utils.quat import quat_to_mat

    sim = _sim(_scene(FAR, robot))
    fdir, _ = finger_frame(sim)
    pos, quat = grasp_pose(sim, 0, {"object": "drawer", "handle": "drawer_slide", "approach": "front"})
    fingers = quat_to_mat(quat) @ fdir
    handle = sim.handle_pos("drawer", "drawer_slide")[0]
    assert fingers[2] < -0.9 and pos[2] > handle[2] + 0.05


# ------------------------------------------------------------------------------------------- feasibility


def test_pull_end_is_checked_only_when_asked_and_at_the_success_fraction():
    assert [t["kind"] for t in stage_targets(OPEN_STAGES)] == ["grasp"]
    items = stage_targets(OPEN_STAGES, articulate=True)
    assert [(t["stage"], t["kind"]) for t in items] == [("00_approach_drawer", "grasp"), ("02_pull_drawer", "articulate")]
    art = items[1]
    assert art["fraction"] == pytest.approx(0.6) and art["grasped"] and not art["closing"]
    assert art["target"] == {"object": "drawer", "handle": "drawer_slide", "approach": "front"}


def test_franka_drawer_near_the_base_fails_the_pull_end_and_passes_farther():
    near = check_feasibility(_scene(NEAR), stage_targets(OPEN_STAGES, articulate=True))
    assert [c.name for c in near] == [FEASIBLE, FEASIBLE]
    assert near[0].passed and not near[1].passed
    assert near[1].data["stage"] == "02_pull_drawer" and near[1].data["reason"] == "ik_failed"
    far = check_feasibility(_scene(FAR), stage_targets(OPEN_STAGES, articulate=True))
    assert all(c.passed for c in far), [c.message for c in far]


def test_pose_variants_found_by_the_check_are_written_into_the_stage_targets():
    from dexforge.scene.config import StageConfig

    checks = [{"name": FEASIBLE, "passed": True, "data": {"stage": "00_approach_drawer", "pose": {"yaw": 0.0, "pitch": 0.35}}},
              {"name": FEASIBLE, "passed": False, "data": {"stage": "02_pull_drawer", "pose": {"yaw": 1.0, "pitch": 0.0}}}]
    var = pose_variants(checks)
    assert var == {"00_approach_drawer": {"yaw": 0.0, "pitch": 0.35}}  # failed checks give no variant
    stages = apply_pose_variants([StageConfig(**s) for s in OPEN_STAGES], var)
    assert stages[0].target["pitch"] == 0.35 and stages[0].target["handle"] == "drawer_slide"
    assert stages[2].target is None


def test_franka_close_pregrasp_too_close_to_the_base_is_moved_away():
    """The open drawer's pre-grasp point 0.22 m from the base has no palm variant with a collision-free IK
    solution; the critic's farther candidates (FARTHER_M) find one."""
    from dexforge.tasks.checks import SceneReport
    from dexforge.tasks.feasibility import feasibility_directives

    stages = [{**OPEN_STAGES[0], "target": {**OPEN_STAGES[0]["target"]}},
              {"name": "01_close_drawer", "instruction": "push the drawer sliding front shut", "method": "RL",
               "control_joint": "arm", "success": "drawer_slide of the drawer is within 5% of closed"}]
    stages[0]["instruction"] = "approach the open sliding front of the drawer"
    cfg = _scene(NEAR, q=0.196, stages=stages)
    targets = stage_targets(cfg.stages, articulate=True)
    report = SceneReport(checks=check_feasibility(cfg, targets))
    assert not report.checks[0].passed
    directives, tried = feasibility_directives(cfg, report, targets, {"drawer": "open"})
    assert directives and any(t["feasible"] for t in tried)
    moved = dict(zip(("move_x", "move_y"), (d.value for d in directives[:2]), strict=True))
    base = np.array([-0.5, 0.0])
    before = np.linalg.norm(np.array(NEAR[:2]) - base)
    after = np.linalg.norm(np.array(NEAR[:2]) + [moved["move_x"], moved["move_y"]] - base)
    assert after > before + 0.1


# ------------------------------------------------------------------------------------------- store


def test_store_carry_target_is_over_the_open_drawer_not_the_chest():
    from dexforge.scene.builder import build_scene

    cube = {"name": "rubik_cube", "asset": "everyday/rubik_cube", "pos": [0.03, -0.03, 0.0]}
    tgt = {"object": "drawer", "inside": "drawer_slide", "open_q": 0.168, "anchor": "top", "offset": [0, 0, 0.07]}
    closed = _scene(FAR, "ur10e_shadow", 0.0, extra=[cube])
    opened = _scene(FAR, "ur10e_shadow", 0.168, extra=[cube])
    pts = []
    for cfg in (closed, opened):
        built, sim = build_scene(cfg), _sim(cfg)
        pts.append(resolve_target_pose(built, sim.world_data(0), tgt)[0])
        if cfg is opened:
            handle = sim.handle_pos("drawer", "drawer_slide")[0]
            centre = sim.object_pos("drawer")[0]
            top = resolve_target_pose(built, sim.world_data(0), {"object": "drawer", "anchor": "top"})[0]
    # resolved before the pull (closed + open_q) = resolved with the drawer open that far
    np.testing.assert_allclose(pts[0], pts[1], atol=1e-6)
    p = pts[1]
    u = (handle - centre)[:2] / np.linalg.norm((handle - centre)[:2])
    along = (p[:2] - centre[:2]) @ u  # the chest's front is 0.2 m from its centre, the board 0.2 + 0.168
    assert 0.2 < along < 0.2 + 0.168 - 0.015
    d = p[:2] - centre[:2]
    assert abs(u[0] * d[1] - u[1] * d[0]) < 0.01  # on the drawer's centre line
    assert p[2] == pytest.approx(top[2] + 0.07, abs=1e-6)
    assert np.linalg.norm(d) > 0.25  # the chest's centre (under its top, where the carry used to end)


def test_inside_names_a_slide_joint():
    from dexforge.errors import ConfigError
    from dexforge.scene.builder import build_scene

    cfg = parse_scene_dict({"name": "c", "robot": {"name": "ur10e_shadow"}, "objects": [
        {"name": "cabinet", "asset": "articulated/cabinet", "pos": [0.3, 0.0, 0.0], "quat": [0, 0, 0, 1]}]})
    built, sim = build_scene(cfg), _sim(cfg)
    with pytest.raises(ConfigError) as ei:
        resolve_target_pose(built, sim.world_data(0), {"object": "cabinet", "inside": "door_hinge"})
    assert ei.value.path == "target.inside" and "slide" in str(ei.value)


def test_drawer_inside_helper_of_the_generated_code():
    """The helper every offline code file defines: over a drawer, the middle of its open part; else the origin."""
    import torch

    from dexforge.actions.codegen import DRAWER_HELPER

    class Env:
        def __init__(self, joints, lim, q):
            self.joints, self.lim, self.q = joints, lim, q

        def joint_names(self, name):
            return self.joints

        def joint_limits(self, name, joint):
            return torch.tensor(self.lim, dtype=torch.float64)

        def handle_pos(self, name, joint):
            return torch.tensor([[0.0, -0.5, 0.12]], dtype=torch.float64)

        def object_pos(self, name):
            return torch.tensor([[0.0, 0.0, 0.0]], dtype=torch.float64)

        def joint_qpos(self, name, joint):
            return torch.tensor([self.q], dtype=torch.float64)

    ns = {"torch": torch}
    exec(DRAWER_HELPER, ns)  # noqa: S102 - our own template
    got = ns["drawer_inside"](Env(("drawer_slide",), [0.0, 0.28], 0.168), "drawer")
    np.testing.assert_allclose(got.numpy(), [[0.0, -0.5 + 0.015 + 0.5 * (0.168 - 0.015), 0.0]], atol=1e-12)
    for env in (Env((), [0, 0], 0.0), Env(("door_hinge",), [0.0, 1.9], 1.0)):
        np.testing.assert_allclose(ns["drawer_inside"](env, "x").numpy(), [[0.0, 0.0, 0.0]])


@pytest.mark.parametrize("joint,span,hook", [("drawer_slide", 0.28, True), ("door_hinge", 1.9, False), (None, None, False)])
def test_a_drawer_handle_may_be_hooked_without_the_thumb(joint, span, hook):
    """Grasp success on a drawer handle accepts three fingers hooked over the bar without the thumb; a door's
    handle and a free object still need the thumb."""
    import torch

    from dexforge.actions import load_actions
    from dexforge.actions.codegen import render_success
    from dexforge.rewards.stage_info import StageFacts

    load_actions()
    f = StageFacts(action="grasp", object="drawer", joint=joint, joint_range=None if span is None else [0.0, span])
    ns = {"torch": torch}
    exec(render_success(f), ns)  # noqa: S102 - our own template

    class Env:
        dt = 0.05
        fingertip_pos = torch.zeros(2, 5, 3, dtype=torch.float64)
        palm_pos = torch.zeros(2, 3, dtype=torch.float64)

        def handle_pos(self, name, j=None):
            return torch.zeros(2, 3, dtype=torch.float64)

        object_pos = start_object_pos = handle_pos

        def object_linvel(self, name):
            return torch.zeros(2, 3, dtype=torch.float64)

        def contact_forces(self, name):  # world 0: thumb + 2 fingers; world 1: 4 fingers, no thumb
            return torch.tensor([[1.0, 1.0, 1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 1.0, 1.0, 1.0, 0.0]], dtype=torch.float64)

        def penetration(self, name=None):
            return torch.zeros(2, dtype=torch.float64)

        def streak(self, key, cond):
            return cond.long() * 100

    out = ns["evaluate"](Env())
    assert out["success"].tolist() == [True, hook]


@pytest.mark.parametrize("robot", ["franka_leap", "ur10e_shadow"])
def test_side_grasp_of_a_standing_bottle_wraps_horizontal_fingers_thumb_up(robot):
    """The side approach frame has the palm x axis up: LEAP's fingers (along palm x) pointed up the bottle and
    its thumb hit the table (``ik_failed`` for "pour the water bottle into the cup"); they are turned horizontal
    with the thumb up. Shadow's fingers (along palm y) are horizontal already."""
    from dexforge.control.primitives import finger_frame, grasp_pose, thumb_dir
    from dexforge.utils.quat import quat_to_mat

    cfg = parse_scene_dict({"name": "b", "robot": {"name": robot}, "objects": [
        {"name": "water_bottle", "asset": "everyday/water_bottle", "pos": [0.05, -0.1, 0.0]}]})
    sim = _sim(cfg)
    fdir, _ = finger_frame(sim)
    _, quat = grasp_pose(sim, 0, {"object": "water_bottle", "anchor": "center", "approach": "side"})
    rot = quat_to_mat(quat)
    assert abs(rot[2, 2]) < 0.05  # palm normal horizontal
    assert abs((rot @ fdir)[2]) < 0.3  # fingers around the bottle, not along it
    if robot == "franka_leap":
        assert (rot @ thumb_dir(sim))[2] > 0.5


def test_letting_go_of_a_handle_lasts_until_the_hand_is_open():
    """A released handle must stay untouched for HANDLE_OPEN_STEPS (the prior opens the hand over 25 steps); a
    released object still needs only REST_STEPS of rest."""
    from dexforge.actions import load_actions
    from dexforge.actions.codegen import render_success
    from dexforge.actions.release import HANDLE_OPEN_STEPS, REST_STEPS
    from dexforge.rewards.stage_info import StageFacts

    load_actions()
    handle = render_success(StageFacts(action="release", object="drawer", joint="drawer_slide", joint_range=[0.0, 0.28]))
    held = render_success(StageFacts(action="release", object="apple", dest="bowl", dest_size=[0.15, 0.15, 0.06]))
    assert f"env.streak('released', free & rest) >= {HANDLE_OPEN_STEPS}" in handle
    assert f"env.streak('released', free & rest) >= {REST_STEPS}" in held
    assert HANDLE_OPEN_STEPS > 25 > REST_STEPS
