"""Per-task CoDex settings and the opt-in options measured on the keyboard and flashlight failures:
the goal scorer's table-clearance term, the side-squeeze grasp constraint, the waypoint move."""

from __future__ import annotations

import numpy as np
import pytest

from dexforge.goals.scoring import ScoreWeights, candidate_geometry, geometric_score
from dexforge.grasp import GraspConfig
from dexforge.grasp.optimize import GraspProblem, _height_excess, _nz_excess
from dexforge.recipes.codex import CodexConfig, gma_config
from dexforge.recipes.codex_primitive import GMAConfig
from dexforge.recipes.codex_tasks import TASKS, CodexTask


def _cand(**kw):
    c = {"distance": 0.01, "cos_aim": 0.8, "tilt": 0.5, "table_penetration": 0.0, "object_penetration": 0.0,
         "upright_required": True}
    c.update(kw)
    return c


def test_clearance_term_prefers_poses_away_from_the_table_and_is_off_by_default():
    off = ScoreWeights().as_dict()
    on = ScoreWeights(clearance_scale=0.03).as_dict()
    low, high = _cand(table_clearance=0.015), _cand(table_clearance=0.08)
    # off: clearance does not change the score (the other tasks' goal searches are unchanged)
    assert geometric_score(low, off)[0] == pytest.approx(geometric_score(high, off)[0])
    s_low, s_high = geometric_score(low, on)[0], geometric_score(high, on)[0]
    base = geometric_score(low, off)[0]
    assert s_low == pytest.approx(base * (1 - np.exp(-0.5)))
    assert s_high == pytest.approx(base * (1 - np.exp(-0.08 / 0.03)))
    assert s_high > s_low
    assert geometric_score(_cand(table_clearance=0.0), on)[0] == 0.0  # touching the table: nothing left


def test_candidate_geometry_measures_table_clearance():
    import mujoco

    from dexforge.goals.scoring import GoalContext
    from dexforge.recipes.codex_tasks import scene_dict
    from dexforge.scene.builder import build_scene
    from dexforge.scene.io import parse_scene_dict

    b = build_scene(parse_scene_dict(scene_dict(TASKS["clean_keyboard"])))
    d = mujoco.MjData(b.model)
    d.qpos[:] = b.init_qpos
    ctx = GoalContext(np.zeros(3), np.array([1.0, 0, 0]), np.array([0.2, -0.2, 0.15]), np.array([0.2, -0.2, 0.03]),
                      True, np.zeros(3), np.array([1.0, 0, 0, 0]))
    q = np.array([1.0, 0, 0, 0])
    g1 = candidate_geometry(b, d, "tool", ctx, np.array([0.0, 0.12, b.table_top_z + 0.05]), q)
    g2 = candidate_geometry(b, d, "tool", ctx, np.array([0.0, 0.12, b.table_top_z + 0.10]), q)
    # upright can lifted 5 cm / 10 cm above the table top: its base is that far from the table
    assert g1["table_clearance"] == pytest.approx(0.05, abs=2e-3)
    assert g2["table_clearance"] == pytest.approx(0.10, abs=2e-3)


def test_side_squeeze_constraint_rejects_pads_pressing_down():
    cfg = GraspConfig(table=True, max_support_nz=0.2)
    v = {"nz": np.array([0.1, -0.3, 0.15])}
    assert _nz_excess(v, cfg) == 0.0
    v_up = {"nz": np.array([0.1, 0.9, 0.15])}  # one side pad on top of a lying tube
    assert _nz_excess(v_up, cfg) == pytest.approx(0.7)
    assert _nz_excess(v_up, GraspConfig(table=True)) == 0.0  # off by default (the paper's formulation)


def test_low_grasp_constraint_rejects_side_pads_above_the_height():
    cfg = GraspConfig(table=True, max_side_height=0.15)
    assert _height_excess({"side_z": np.array([0.12, 0.149, 0.05])}, cfg) == 0.0
    assert _height_excess({"side_z": np.array([0.12, 0.19, 0.05])}, cfg) == pytest.approx(0.04)
    assert _height_excess({"side_z": np.array([0.3, 0.3, 0.3])}, GraspConfig()) == 0.0  # off by default


def test_low_grasp_synthesis_puts_the_side_pads_low_and_the_activation_pad_on_the_button():
    from dexforge.grasp.functional import activation_site, synthesize
    from dexforge.grasp.hand import FINGER_ORDER, hand_object

    cfg = GraspConfig(table=True, max_side_height=0.15)
    gs = synthesize("functional/air_duster", num=2, seed=0, config=cfg)
    assert all(g.feasible for g in gs)
    h = hand_object("functional/air_duster", True)
    p_act, _ = activation_site("functional/air_duster")
    for g in gs:
        h.data.qpos[h.free_qadr : h.free_qadr + 7] = g.q[:7]
        h.data.qpos[h.joint_qadr] = g.q[7:]
        import mujoco

        mujoco.mj_forward(h.model, h.data)
        k = FINGER_ORDER.index(g.finger)
        pts = np.array([h.nearest(int(h.probe_geom[j]))[1] for j in range(4)])  # contact points, object frame
        side = [j for j in range(4) if j != k]
        assert pts[side, 2].max() <= 0.15 + 1e-4  # every other pad at or below 15 cm on the 20 cm can
        assert np.linalg.norm(pts[k] - p_act) <= cfg.delta_dist + 1e-4  # the activation pad on the button


def test_side_squeeze_values_are_the_side_pads_outward_normals():
    from dexforge.grasp.hand import hand_object
    from dexforge.grasp.init import sample_initial

    # a ball on the table (the side-squeeze constraint was measured on the flashlight when it lay on its side;
    # it stands now): the outward normal's z varies over the surface, so its gradient is not zero
    h = hand_object("everyday/tennis_ball", True)
    p, d = np.array([0.0, 0.0, 0.067]), np.array([0.0, 0.0, -1.0])
    s = sample_initial(h, p, d, np.random.default_rng(0), finger="index", candidates=4, max_support_nz=0.2)
    prob = GraspProblem(h, s, p, d, GraspConfig(table=True, max_support_nz=0.2))
    v = prob.eval(s.x0)
    c = v["contacts"]
    side = [0, 2, 3]  # thumb, middle, ring: every pad but the index (the activation finger)
    assert np.allclose(v["nz"], c.normal[side, 2])
    # the gradient is the normal's z row: a small step along it changes nz as predicted
    step = 1e-4 * v["grad_nz"][0] / max(np.linalg.norm(v["grad_nz"][0]), 1e-12)
    v2 = prob.eval(s.x0 + step)
    assert v2["nz"][0] - v["nz"][0] == pytest.approx(v["grad_nz"][0] @ step, rel=0.2, abs=1e-7)


def test_task_overrides_reach_the_primitive_and_the_pool():
    plain = gma_config(TASKS["spray_whiteboard"])
    assert plain == GMAConfig()
    t = CodexTask("x", "do x", "functional/air_duster", "codex/keyboard", ("keys",),
                  primitive=(("move_waypoints", 4), ("move_steps", 90)), pool=5)
    g = gma_config(t)
    assert g.move_waypoints == 4 and g.move_steps == 90 and g.total_steps == GMAConfig().total_steps + 30
    assert TASKS["clean_keyboard"].pool == 8 and CodexConfig().pool == 3
    with pytest.raises(TypeError):
        gma_config(CodexTask("y", "do y", "functional/air_duster", "codex/keyboard", ("keys",),
                             primitive=(("no_such_field", 1.0),)))


def test_waypoint_path_starts_at_the_measured_joints_and_follows_the_line():
    import mujoco

    from dexforge.recipes.codex_primitive import GraspMoveActuate
    from dexforge.recipes.codex_tasks import scene_dict
    from dexforge.scene.builder import build_scene
    from dexforge.scene.io import parse_scene_dict
    from dexforge.sim.batch import BatchSim

    b = build_scene(parse_scene_dict(scene_dict(TASKS["spray_whiteboard"])))
    sim = BatchSim.from_scene(b, 2, seed=0)
    sim.reset()
    prim = GraspMoveActuate(sim, "tool", GMAConfig(move_waypoints=4))
    p0, q0 = sim.palm_pos.copy(), sim.palm_quat.copy()
    p1 = p0 + np.array([[0.06, 0.0, -0.04], [0.0, -0.05, 0.03]])
    wps = prim._ik_path(p0, q0, p1, q0, 4)
    assert wps.shape == (5, 2, len(prim.arm))
    assert np.allclose(wps[0], sim.robot_qpos[:, prim.arm])
    lay = sim.layout
    d = mujoco.MjData(sim.model)
    state = sim.get_state()
    for j in range(1, 5):
        for i in range(2):
            d.qpos[:] = state[i, prim._q_off : prim._q_off + sim.model.nq]
            d.qpos[lay.qpos_adr[prim.arm]] = wps[j, i]
            mujoco.mj_kinematics(sim.model, d)
            want = p0[i] + (p1[i] - p0[i]) * j / 4
            assert np.linalg.norm(d.site_xpos[b.robot.palm_site_id] - want) < 3e-3


def test_iterated_press_reaches_the_commanded_fingertip_point():
    import mujoco

    from dexforge.recipes.codex_primitive import Episode, GraspMoveActuate
    from dexforge.recipes.codex_tasks import scene_dict
    from dexforge.scene.builder import build_scene
    from dexforge.scene.io import parse_scene_dict
    from dexforge.sim.batch import BatchSim

    b = build_scene(parse_scene_dict(scene_dict(TASKS["clean_keyboard"])))
    sim = BatchSim.from_scene(b, 1, seed=0)
    sim.reset()
    tp, tq = sim.object_pos("tool").copy(), sim.object_quat("tool").copy()
    finger = 2  # middle
    prim = GraspMoveActuate(sim, "tool", GMAConfig())
    cols = prim.finger_cols[finger]  # mcp, rot, pip, dip
    adr = sim.layout.qpos_adr[prim.hand[cols]]
    site = sim.layout.fingertip_site_ids[finger]
    d = mujoco.MjData(sim.model)
    q0 = sim.get_state()[0, prim._q_off : prim._q_off + sim.model.nq].copy()
    # a reachable point along a curved path: where the fingertip is with the mcp and pip flexed 0.2 rad more (4 cm)
    d.qpos[:] = q0
    d.qpos[adr] += np.array([0.2, 0.0, 0.2, 0.0])
    mujoco.mj_kinematics(sim.model, d)
    target = d.site_xpos[site].copy()
    ep = Episode(np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]]), np.zeros((1, 16)), np.array([finger]),
                 tp, tq, np.zeros(3), np.array([1.0, 0, 0]), d_act_obj=np.array([0.0, 0.0, -1.0]),
                 p_act_obj=quat_rotate_inv(tq[0], target - tp[0]))
    errs = {}
    for it in (1, 5):
        prim = GraspMoveActuate(sim, "tool", GMAConfig(press_iterations=it, press_depth=0.0))
        dq = prim._press_delta(ep, tp, tq)[0]  # [16]
        assert np.all(dq[np.setdiff1d(np.arange(16), cols)] == 0)  # only the activation finger moves
        d.qpos[:] = q0
        d.qpos[sim.layout.qpos_adr[prim.hand]] += dq
        mujoco.mj_kinematics(sim.model, d)
        errs[it] = float(np.linalg.norm(d.site_xpos[site] - target))
    assert errs[5] < 0.5 * errs[1]  # one linear step misses a curved reach; iterating closes the gap
    assert errs[5] < 0.002


def quat_rotate_inv(q, v):
    from dexforge.utils.quat import quat_conj, quat_rotate

    return quat_rotate(quat_conj(q), v)
