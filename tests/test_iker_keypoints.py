"""IKER keypoints: proposal, tracking, overlay, the relation grammar, the planner and program validation."""

from __future__ import annotations

import numpy as np
import pytest

from dexforge.errors import ConfigError
from dexforge.keypoints.camera import IKER_CAMERA, project
from dexforge.keypoints.grammar import goals, parse
from dexforge.keypoints.overlay import overlay_keypoints
from dexforge.keypoints.planner import next_stage
from dexforge.keypoints.pose import kabsch, mat_to_rpy, pose7_to_rpy6, rpy6_to_pose7
from dexforge.keypoints.proposal import ProposalConfig, extremity_keypoints, propose_keypoints
from dexforge.keypoints.tracking import KeypointTracker
from dexforge.recipes.iker_scenarios import CHAIN, SCENARIOS
from dexforge.scene.builder import build_scene

W, H = 640, 480


def _setup(scene):
    built = build_scene(scene)
    data = built.make_data()
    kps = propose_keypoints(built, data, IKER_CAMERA.name, W, H)
    tr = KeypointTracker(kps)
    kp = tr.as_dict(tr.world_from_data(built, data))
    return built, data, kps, kp, dict(zip(kps.ids, kps.objects, strict=True))


def _meta(built):
    return {n: {"category": o.info.category, "static": bool(o.free_qpos_adr is None or o.info.fixed_base)}
            for n, o in built.objects.items()}


def test_extremity_keypoints_are_box_face_centres():
    g = np.stack(np.meshgrid(*[np.linspace(-1, 1, 5)] * 3), -1).reshape(-1, 3) * np.array([0.2, 0.1, 0.03])
    pts = g + np.array([0.5, -0.2, 0.03])
    kp = extremity_keypoints(pts)
    want = {(0.7, -0.2, 0.03), (0.3, -0.2, 0.03), (0.5, -0.1, 0.03), (0.5, -0.3, 0.03), (0.5, -0.2, 0.06),
            (0.5, -0.2, 0.0)}
    assert {tuple(np.round(p, 4) + 0.0) for p in kp} == want


def test_proposal_static_on_upward_surface_and_pixels_apart():
    built, data, kps, kp, owners = _setup(SCENARIOS["shoe_place"].config(0))
    assert kps.ids == [str(i + 1) for i in range(len(kps))]
    rack = np.array([kp[i] for i in kps.of("shoe_rack")])
    assert len(rack) == ProposalConfig().static_keypoints
    assert np.allclose(rack[:, 2], 0.12, atol=2e-3)  # the rack's top board
    rack_pos = np.array(built.config.objects[0].pos)
    assert np.all(np.abs(rack[:, :2] - rack_pos[:2]) <= np.array([0.15, 0.30]) + 1e-6)
    shoe = np.array([kp[i] for i in kps.of("left_shoe")])
    assert 4 <= len(shoe) <= 6
    assert shoe[:, 2].max() > 0.06 and shoe[:, 2].min() < 0.01  # top and sole
    uv, vis = project(built.model, data, IKER_CAMERA.name, np.array(list(kp.values())), W, H)
    assert vis.all()
    d = np.linalg.norm(uv[:, None] - uv[None], axis=-1) + np.eye(len(uv)) * 1e9
    assert d.min() >= ProposalConfig().min_pixels
    assert kps.static["shoe_rack"] and not kps.static["left_shoe"] and kps.static["table"]


def test_tracking_follows_bodies_in_batched_sim():
    from dexforge.sim.batch import BatchSim

    scene = SCENARIOS["book_push"].config(1)
    built, data, kps, kp, owners = _setup(scene)
    sim = BatchSim.from_scene(built, 3)
    tr = KeypointTracker(kps)
    w = tr.world(sim)  # [N, K, 3]
    assert w.shape == (3, len(kps), 3)
    assert np.allclose(w[0], np.array(list(kp.values())), atol=1e-6)
    for _ in range(20):
        sim.step()
    d = sim.world_data(1)
    assert np.allclose(tr.world(sim)[1], tr.world_from_data(built, d), atol=1e-6)


def test_overlay_draws_marks_and_axes():
    rgb = np.zeros((H, W, 3), np.uint8)
    out = overlay_keypoints(rgb, np.array([[100.0, 100.0], [300.0, 200.0]]), ["1", "2"], ["a", "b"])
    assert out.shape == rgb.shape and out.dtype == np.uint8
    assert out[100, 100].any() and out[200, 300].any()
    corner = out[H - 80 :, W - 80 :]
    assert (corner == 255).all(-1).sum() > 50  # the white axes marker at the bottom right
    assert not out[H // 2, 20].any()


@pytest.mark.parametrize("text, movers, relation, ref, grasp, mods", [
    ("place the left shoe on the shoe rack", ["left_shoe"], "on", "shoe_rack", True, ()),
    ("push the right shoe next to the left shoe", ["right_shoe"], "right_of", "left_shoe", False, ()),
    ("slide the red book so it is aligned with the blue book", ["red_book"], "aligned_with", "blue_book", False, ()),
    ("push the blue book to the edge of the table", ["blue_book"], "at_edge", "table", False, ()),
    ("stand the red book upright on the shelf", ["red_book"], "on", "shelf", True, ("upright",)),
    ("put both shoes onto the shoe rack", ["left_shoe", "right_shoe"], "on", "shoe_rack", True, ()),
    ("move the right shoe in front of the shoe box", ["right_shoe"], "in_front_of", "shoe_box", True, ()),
    ("move the right shoe behind the blue book", ["right_shoe"], "behind", "blue_book", True, ()),
    ("place the red book to the left of the blue book", ["red_book"], "left_of", "blue_book", True, ()),
    ("flip the red book on the shelf", ["red_book"], "on", "shelf", True, ("flipped",)),
    ("put the red book in the shoe box", ["red_book"], "in", "shoe_box", True, ()),
])
def test_grammar(text, movers, relation, ref, grasp, mods):
    objs = {"shoe_rack": {"category": "furniture", "static": True}, "left_shoe": {"category": "shoe"},
            "right_shoe": {"category": "shoe"}, "shoe_box": {"category": "container"},
            "red_book": {"category": "book"}, "blue_book": {"category": "book"},
            "shelf": {"category": "furniture", "static": True}}
    p = parse(text, objs)
    assert (p.movers, p.relation, p.reference, p.grasp, p.modifiers) == (movers, relation, ref, grasp, mods)
    assert [g.mover for g in goals(p)] == movers


def test_grammar_errors_name_the_instruction():
    objs = {"cube": {"category": "toy"}}
    with pytest.raises(ConfigError, match="instruction"):
        parse("place the cube", objs)
    with pytest.raises(ConfigError, match="no movable object"):
        parse("put the banana on the table", objs)


def test_planner_shoe_on_rack_then_done():
    built, data, kps, kp, owners = _setup(SCENARIOS["shoe_place"].config(0))
    st = next_stage("place the left shoe on the shoe rack", kp, owners, _meta(built))
    assert not st.done and st.goal.mover == "left_shoe" and st.goal.grasp
    shoe_ids = kps.of("left_shoe")
    t = np.array([st.targets[i] for i in shoe_ids])
    rack = np.array([kp[i] for i in kps.of("shoe_rack")])
    assert t[:, 2].min() == pytest.approx(0.12 + 0.005, abs=0.01)  # sole on the board
    assert np.allclose(t[:, :2].mean(0), rack[:, :2].mean(0), atol=0.03)
    # the shoe's shape is kept (a rigid move): pairwise distances unchanged
    s = np.array([kp[i] for i in shoe_ids])
    assert np.allclose(np.linalg.norm(t[:, None] - t[None], axis=-1), np.linalg.norm(s[:, None] - s[None], axis=-1))
    moved = {**kp, **{i: st.targets[i] for i in shoe_ids}}
    assert next_stage("place the left shoe on the shoe rack", moved, owners, _meta(built)).done


def test_planner_chain_makes_room_then_places_pair():
    built, data, kps, kp, owners = _setup(CHAIN.config(0))
    instr = "place both shoes on the shoe rack"
    order = []
    for _ in range(4):
        st = next_stage(instr, kp, owners, _meta(built))
        if st.done:
            break
        order.append((st.goal.mover, st.goal.grasp))
        kp = {**kp, **st.targets}
    assert order == [("shoe_box", False), ("left_shoe", True), ("right_shoe", True)]
    assert st.done
    left = np.mean([kp[i] for i in kps.of("left_shoe")], 0)
    right = np.mean([kp[i] for i in kps.of("right_shoe")], 0)
    box = np.mean([kp[i] for i in kps.of("shoe_box")], 0)
    assert box[1] > left[1] > right[1]  # box pushed to +y, the left shoe left of the right one
    assert left[2] > 0.12 and right[2] > 0.12


def test_pose_helpers_round_trip_and_kabsch():
    p6 = np.array([0.1, -0.2, 0.3, 0.3, -0.4, 1.2])
    assert np.allclose(pose7_to_rpy6(rpy6_to_pose7(p6)), p6)
    from dexforge.utils.quat import quat_to_mat

    R = quat_to_mat(rpy6_to_pose7(p6)[3:])
    assert np.allclose(mat_to_rpy(R), p6[3:])
    src = np.random.default_rng(0).normal(size=(6, 3))
    R2, t2 = kabsch(src, src @ R.T + np.array([1.0, 2.0, 3.0]))
    assert np.allclose(R2, R) and np.allclose(t2, [1, 2, 3])


@pytest.mark.parametrize("name", [*SCENARIOS, "chain"])
def test_every_scenario_configuration_needs_a_move(name):
    """The scenario registry: 10 distinct start configurations, same objects and furniture in each, and the
    offline model's first stage moves the same object by more than the 5 cm success radius."""
    sc = CHAIN if name == "chain" else SCENARIOS[name]
    scenes = [sc.config(i) for i in range(10)]
    starts = {tuple(o.pos) for s in scenes for o in s.objects if not o.fixed}
    assert len(starts) >= 10
    assert len({tuple((o.name, o.asset, o.fixed, tuple(o.pos) if o.fixed else None) for o in s.objects)
                for s in scenes}) == 1
    movers = set()
    for s in scenes[::3]:
        built, data, kps, kp, owners = _setup(s)
        st = next_stage(s.instruction, kp, owners, _meta(built))
        assert not st.done
        movers.add(st.goal.mover)
        d = np.mean([np.linalg.norm(st.targets[i] - kp[i]) for i in kps.of(st.goal.mover)])
        assert d > 0.05
    assert len(movers) == 1


def test_held_out_judge():
    from dexforge.recipes.iker_scenarios import held_out, held_out_check

    q = [1.0, 0, 0, 0]
    assert held_out(0).instruction == "put the notebook onto the shelf"
    assert held_out_check(0, {"shelf": [0.28, -0.1, 0, *q], "notebook": [0.3, -0.05, 0.1, *q]})
    assert not held_out_check(0, {"shelf": [0.28, -0.1, 0, *q], "notebook": [-0.05, 0.2, 0.0, *q]})
    assert held_out_check(1, {"shoe_box": [0.15, 0.1, 0, *q], "sneaker": [-0.05, 0.12, 0.0, *q]})
    assert not held_out_check(1, {"shoe_box": [0.15, 0.1, 0, *q], "sneaker": [0.05, -0.25, 0.0, *q]})
    assert held_out_check(2, {"blue_book": [0.12, -0.05, 0, *q], "left_shoe": [0.13, 0.15, 0.0, *q]})
    assert not held_out_check(2, {"blue_book": [0.12, -0.05, 0, *q], "left_shoe": [0.13, -0.2, 0.0, *q]})


def test_upright_turns_every_lying_book_the_same_way():
    """``upright`` of a lying object has two minimal rotations; the writer fixes the sense by the world frame
    (the -y end rises), so the ten book_reorient configurations share one rotation sense."""
    for i in (0, 3, 6):
        built, data, kps, kp, owners = _setup(SCENARIOS["book_reorient"].config(i))
        st = next_stage("stand the book upright on the shelf", kp, owners, _meta(built))
        ids = kps.of("book")
        lowest_y = min(ids, key=lambda k: kp[k][1])
        assert max(ids, key=lambda k: st.targets[k][2]) == lowest_y
        span = np.ptp([st.targets[k][2] for k in ids])
        assert span == pytest.approx(0.24, abs=0.01)  # the 24 cm long axis stands vertical
