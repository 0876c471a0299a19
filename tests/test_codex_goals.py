"""CoDex goal search: geometric scorer, candidate parameterizations, VLM-CEM on a task scene, reward terms."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from dexforge.fm import get_client
from dexforge.goals.cem import CEMConfig, cem_pose, directional_pose, score_batch, search
from dexforge.goals.pivot import se3_pose, translation_pose
from dexforge.goals.scoring import GoalContext, ScoreWeights, geometric_score
from dexforge.recipes.codex_rl import RewardConfig, observe, reward_terms
from dexforge.utils.quat import quat_from_axis_angle, quat_mul, quat_rotate

W = ScoreWeights().as_dict()


def _cand(**kw):
    c = {"distance": 0.0, "cos_aim": 1.0, "tilt": 0.0, "table_penetration": 0.0, "object_penetration": 0.0,
         "upright_required": True}
    c.update(kw)
    return c


def test_geometric_score_values():
    assert geometric_score(_cand(), W)[0] == pytest.approx(1.0)
    assert geometric_score(_cand(distance=0.04), W)[0] == pytest.approx(np.exp(-1.0))
    assert geometric_score(_cand(cos_aim=0.0), W)[0] == pytest.approx(0.5**4)
    assert geometric_score(_cand(tilt=0.6), W)[0] == pytest.approx(np.exp(-1.0))
    assert geometric_score(_cand(tilt=0.6, upright_required=False), W)[0] == pytest.approx(1.0)
    s, why = geometric_score(_cand(table_penetration=0.01), W)
    assert s == 0.0 and "table" in why


def _ctx():
    q0 = quat_from_axis_angle([0, 0, 1], 0.3)
    return GoalContext(np.array([0.05, 0.0, 0.2]), np.array([1.0, 0, 0]), np.array([0.3, -0.1, 0.25]),
                       np.array([0.4, -0.1, 0.25]), True, np.array([0.0, 0.1, 0.0]), q0)


def test_candidate_parameterizations():
    ctx = _ctx()
    p, q = cem_pose(ctx, np.zeros(6))  # zero sample: orientation kept, effect point exactly on the goal
    assert np.allclose(p + quat_rotate(q, ctx.p_eff_obj), ctx.goal) and np.allclose(q, ctx.start_quat)
    p, q = directional_pose(ctx, np.array([0.05]))
    axis = quat_rotate(ctx.start_quat, ctx.axis_obj)
    assert np.allclose(p + quat_rotate(q, ctx.p_eff_obj), ctx.goal + 0.05 * axis)
    # PIVOT: T_cand = T_current o T_delta (delta in the tool frame)
    p, q = se3_pose(ctx, np.array([90.0, 0, 0, 0.1, 0, 0]))
    assert np.allclose(p, ctx.start_pos + quat_rotate(ctx.start_quat, [0.1, 0, 0]))
    assert np.allclose(q, quat_mul(ctx.start_quat, quat_from_axis_angle([0, 0, 1], np.pi / 2)))
    p, q = translation_pose(ctx, np.array([0.0, 0.0, 0.1]))
    assert np.allclose(p, ctx.start_pos + [0, 0, 0.1]) and np.allclose(q, ctx.start_quat)


class _Scripted:
    def __init__(self, replies):
        self.replies, self.feedback = list(replies), []

    def ask(self, prompt_id, variables=None, **kw):
        from dexforge.fm import Reply

        self.feedback.append(kw.get("feedback"))
        return Reply(text=self.replies.pop(0))


def test_score_batch_validates_and_re_asks():
    geoms = [_cand(), _cand(distance=0.1)]
    fake = _Scripted(['{"1": {"score": 1.4}}', '{"1": {"score": 0.9, "description": "ok"}, "2": {"score": 0.1}}'])
    out = score_batch(fake, "t", "tool", geoms, [], ScoreWeights(), 0)
    assert [s for s, _ in out] == [0.9, 0.1]
    assert "outside [0, 1]" in fake.feedback[1] or 'candidate "2"' in fake.feedback[1]


def test_vlm_cem_finds_a_close_aimed_goal():
    from dexforge.recipes.codex_tasks import TASKS, scene_dict
    from dexforge.render.offscreen import RenderSettings, SceneRenderer
    from dexforge.scene.builder import build_scene
    from dexforge.scene.io import parse_scene_dict

    t = TASKS["spray_plant"]
    b = build_scene(parse_scene_dict(scene_dict(t)))
    d = b.make_data()
    obj, tgt = b.object("tool"), b.object("target")
    sid = tgt.site_ids["target"]
    aim = d.site_xpos[sid].copy()
    rot = d.xmat[obj.body_id].reshape(3, 3)
    p_eff = rot.T @ (d.site_xpos[obj.site_ids["effector"]] - d.xpos[obj.body_id])
    axis = rot.T @ d.site_xmat[obj.site_ids["functional_axis"]].reshape(3, 3)[:, 2]
    ctx = GoalContext(p_eff, axis, aim + t.standoff * d.site_xmat[sid].reshape(3, 3)[:, 2], aim, True,
                      d.xpos[obj.body_id].copy(), d.xquat[obj.body_id].copy())
    with SceneRenderer(b.model, RenderSettings(96, 72)) as r:
        res = search(get_client("heuristic"), t.instruction, "spray bottle", b, r, "tool", ctx, "vlm-cem",
                     CEMConfig(iterations=2, candidates=6), seed=0)
    assert len(res.rounds) == 2 and all(len(x) == 6 for x in res.rounds)
    first_best = max(c["score"] for c in res.rounds[0])
    assert res.score >= first_best and res.score > 0.3
    assert res.geometry["distance"] < 0.05 and res.geometry["table_penetration"] <= 0.002


def _outcome(n=3, **kw):
    base = dict(stable=np.ones(n, bool), lifted=np.ones(n, bool), moved=np.ones(n, bool),
                actuated=np.ones(n, bool), holistic=np.ones(n, bool), drift=np.zeros(n), eff_dist=np.zeros(n),
                axis_cos=np.ones(n), upright_cos=np.ones(n), act_level=np.full(n, 2.0),
                finger_force=np.full(n, 5.0), collision=np.zeros(n, bool), frames=[])
    base.update(kw)
    return SimpleNamespace(**base)


def test_reward_terms_follow_table_2():
    cfg = RewardConfig()
    total, terms = reward_terms(_outcome(), cfg)
    assert np.allclose(total, 14.0 / 15.0)  # every flag and shaped term at 1: (1+1+1+1+2+1+1+1+5)/15
    assert set(terms) == {"stable", "lift", "upright", "align_flag", "align", "force", "force_flag", "collision",
                          "success"}
    total, _ = reward_terms(_outcome(drift=np.array([0.0, 0.2, 0.1])), cfg)
    assert total[1] == 0.0 and total[0] > 0 and total[2] > 0  # reset on drift > 0.15
    nothing = _outcome(stable=np.zeros(3, bool), lifted=np.zeros(3, bool), moved=np.zeros(3, bool),
                       actuated=np.zeros(3, bool), holistic=np.zeros(3, bool), eff_dist=np.full(3, 0.5),
                       axis_cos=np.full(3, -1.0), upright_cos=np.full(3, -1.0), act_level=np.zeros(3),
                       finger_force=np.zeros(3), collision=np.ones(3, bool))
    assert np.allclose(reward_terms(nothing, cfg)[0], 0.0)


def test_observation_layout():
    from dexforge.recipes.codex_primitive import Episode

    n = 4
    ep = Episode(np.ones((n, 3)), np.tile([1.0, 0, 0, 0], (n, 1)), np.zeros((n, 16)), np.arange(n),
                 np.zeros((n, 3)), np.tile([1.0, 0, 0, 0], (n, 1)), np.zeros(3), np.array([1.0, 0, 0]))
    obs = observe(ep)
    assert obs.shape == (n, 23) and obs.dtype == np.float32
    assert np.allclose(obs[:, :3], 1.0) and np.allclose(obs[:, 3:6], 0.0) and np.allclose(obs[:, 22], np.arange(n) / 3)
