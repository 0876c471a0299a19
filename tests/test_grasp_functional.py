"""Functional grasp synthesis on the LEAP hand (dexforge.grasp.functional, .hand, .init, .verify)."""

from __future__ import annotations

import numpy as np
import pytest

from dexforge.grasp import GraspConfig, activation_site, synthesize
from dexforge.grasp.hand import FINGER_ORDER, hand_object
from dexforge.grasp.init import sample_initial
from dexforge.grasp.optimize import GraspProblem
from dexforge.grasp.verify import verify_in_mujoco

OBJ = "functional/air_duster"


@pytest.fixture(scope="module")
def grasps():
    return synthesize(OBJ, num=2, seed=3)


def test_grasps_meet_the_constraints(grasps):
    cfg = GraspConfig()
    h = hand_object(OBJ)
    p_act, _ = activation_site(OBJ)
    assert len(grasps) == 2
    for g in grasps:
        assert g.feasible, g.summary()
        assert g.finger in FINGER_ORDER
        assert g.metric >= cfg.l_min and g.metric <= 1 / 16
        assert g.activation_distance <= cfg.delta_dist < 0.01
        assert 0 <= g.activation_angle <= cfg.delta_angle_deg
        assert np.all(g.contact_dist <= cfg.contact_tol + 1e-4)  # every pad capsule touches (or sinks < margin)
        assert np.all(g.contact_dist >= -cfg.penetration_margin - 1e-4)
        assert g.max_penetration <= cfg.penetration_margin + 1e-4
        assert g.q.shape == (23,) and np.linalg.norm(g.q[3:7]) == pytest.approx(1.0)
        assert np.all(g.q[7:] >= h.joint_range[:, 0] - 1e-9) and np.all(g.q[7:] <= h.joint_range[:, 1] + 1e-9)
        assert g.seconds > 0 and g.cpu_seconds > 0 and g.attempts >= 1
        # the activation finger's pad really is at p_act: recompute from q with MuJoCo
        d = h.data
        d.qpos[:] = h.model.qpos0
        d.qpos[h.free_qadr:h.free_qadr + 7] = g.q[:7]
        d.qpos[h.joint_qadr] = g.q[7:]
        h.set_qpos(d.qpos.copy(), jacobians=False)
        k = FINGER_ORDER.index(g.finger)
        _, point, _ = h.nearest(int(h.probe_geom[k]))
        assert np.linalg.norm(point - p_act) == pytest.approx(g.activation_distance, abs=1e-6)
    assert set(g.summary()) >= {"feasible", "metric", "activation_distance", "activation_angle", "seconds"}


def test_verification_catches_penetration(grasps):
    h = hand_object(OBJ)
    g = grasps[0]
    ok = verify_in_mujoco(h, g.q, contact_tol=1.5e-3, penetration_margin=2e-3)
    assert ok.ok and ok.contacts >= 4
    q = g.q.copy()
    com = h.object_com
    q[:3] += 0.02 * (com - q[:3]) / np.linalg.norm(com - q[:3])  # push the hand 2 cm into the object
    bad = verify_in_mujoco(h, q, contact_tol=1.5e-3, penetration_margin=2e-3)
    assert not bad.ok and bad.max_penetration > 2e-3


def test_initial_sample_places_the_activation_pad():
    h = hand_object(OBJ)
    p, d = activation_site(OBJ)
    s1 = sample_initial(h, p, d, np.random.default_rng(7), finger="index", candidates=4)
    s2 = sample_initial(h, p, d, np.random.default_rng(7), finger="index", candidates=4)
    assert np.array_equal(s1.x0, s2.x0) and np.array_equal(s1.ref_pos, s2.ref_pos)  # deterministic per seed
    prob = GraspProblem(h, s1, p, d, GraspConfig())
    v = prob.eval(s1.x0)
    assert v["act_dist"] < 1e-3  # closed-form IK: the pad touches p_act ...
    assert v["act_cos"] > 0.999  # ... facing along d_act
    assert abs(v["contact"][FINGER_ORDER.index("index")]) < 1e-3


def test_problem_gradients_match_finite_differences():
    h = hand_object(OBJ)
    p, d = activation_site(OBJ)
    s = sample_initial(h, p, d, np.random.default_rng(0), finger="thumb", candidates=2)
    prob = GraspProblem(h, s, p, d, GraspConfig())
    x = s.x0 + np.r_[np.full(3, 0.002), np.full(3, 0.03), np.full(16, 0.03)]
    v = {k: np.copy(val) for k, val in prob.eval(x).items() if k != "contacts"}
    for i in (0, 4, 9, 20):
        e = np.zeros(22)
        e[i] = 1e-6
        vp = {k: np.copy(prob.eval(x + e)[k]) for k in ("contact", "act_sq", "act_cos")}
        vm = {k: np.copy(prob.eval(x - e)[k]) for k in ("contact", "act_sq", "act_cos")}
        for k, gk in (("contact", "grad_contact"), ("act_sq", "grad_act_sq"), ("act_cos", "grad_act_cos")):
            fd = (vp[k] - vm[k]) / 2e-6
            assert np.allclose(np.asarray(v[gk])[..., i], fd, atol=2e-4), (k, i)


def test_table_option_keeps_the_hand_above_the_support_plane():
    import mujoco

    from dexforge.grasp.hand import TABLE_GEOM

    (g,) = synthesize("functional/hot_glue_gun", num=1, seed=0, config=GraspConfig(table=True))
    assert g.feasible and g.table
    h = hand_object("functional/hot_glue_gun", True)
    d = mujoco.MjData(h.model)
    d.qpos[h.free_qadr:h.free_qadr + 7] = g.q[:7]
    d.qpos[h.joint_qadr] = g.q[7:]
    mujoco.mj_forward(h.model, d)
    table = h.model.geom(TABLE_GEOM).id
    assert table not in h.object_geoms  # an obstacle, never a contact surface
    depth = [-c.dist for c in d.contact[:d.ncon] if table in (c.geom1, c.geom2)]
    assert max(depth, default=0.0) <= GraspConfig().penetration_margin + 1e-4


def test_bad_requests_raise():
    with pytest.raises(ValueError, match="d_act"):
        synthesize(OBJ, [0, 0, 0.2], [0, 0, 0], num=1)
    with pytest.raises(ValueError, match="p_act .* cm from the surface"):
        synthesize(OBJ, [0.3, 0, 0.1], [0, 0, -1], num=1)
    with pytest.raises(ValueError, match="algorithm"):
        synthesize(OBJ, num=1, config=GraspConfig(algorithm="GN_ISRES"))
    with pytest.raises(ValueError, match="finger"):
        synthesize(OBJ, num=1, finger="pinky")
    with pytest.raises(Exception, match="no_such_tool"):
        synthesize("functional/no_such_tool", num=1)
