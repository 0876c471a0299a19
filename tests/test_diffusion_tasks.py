"""Non-door diffusion tasks: goal samplers (full / train-half / test-half), task success, the scripted
relocate demonstrator, vector / yaw goal energies and a tiny relocate + hammer eval through the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("diffusers")
pytest.importorskip("gymnasium_robotics")

from dexforge.diffusion import guidance as G  # noqa: E402
from dexforge.diffusion.envs import (  # noqa: E402
    HAMMER_FULL_DEPTH,
    HAMMER_HALF_DEPTH,
    LAYOUTS,
    get_task,
    goal_difference,
    goal_quantity,
    make_env,
    quat_yaw,
    reset_episode,
    set_goal,
    task_success,
)
from dexforge.errors import ConfigError  # noqa: E402


@pytest.fixture(scope="module")
def envs():
    torch.set_num_threads(1)
    out = {k: make_env(k, max_episode_steps=20) for k in ("pen", "relocate", "block", "hammer")}
    for e in out.values():
        e.reset(seed=0)
    yield out
    for e in out.values():
        e.close()


def test_goal_samplers_put_goals_in_the_right_half(envs):
    rng = np.random.default_rng(0)
    for gs, sign in (("train-half", 1), ("test-half", -1)):
        for _ in range(6):
            g = set_goal("pen", envs["pen"], gs, rng)  # desired pen axis
            assert g.shape == (3,) and abs(np.linalg.norm(g) - 1) < 1e-6 and sign * g[0] > 0
            assert np.allclose(envs["pen"].unwrapped._get_obs()[36:39], g)  # the env sees the new target
            g = set_goal("relocate", envs["relocate"], gs, rng)  # target position
            u = envs["relocate"].unwrapped
            assert sign * g[0] >= 0.02 and abs(g[1]) <= 0.2 and 0.15 <= g[2] <= 0.35
            assert np.allclose(u.data.site_xpos[u.target_obj_site_id], g)
            g = set_goal("block", envs["block"], gs, rng)  # yaw
            assert g.shape == (1,) and sign * g[0] > 0 and abs(g[0]) < math.pi
            assert abs(quat_yaw(np.asarray(envs["block"].unwrapped.goal[3:])) - g[0]) < 1e-9
    full = np.array([set_goal("relocate", envs["relocate"], "full", rng)[0] for _ in range(40)])
    assert full.min() < 0 < full.max()  # the full set spans both halves
    assert set_goal("hammer", envs["hammer"], "test-half", rng)[0] == HAMMER_HALF_DEPTH
    assert set_goal("hammer", envs["hammer"], "train-half", rng)[0] == HAMMER_FULL_DEPTH
    with pytest.raises(ConfigError, match="goal set"):
        set_goal("pen", envs["pen"], "left", rng)


def test_reset_episode_goals_follow_the_task(envs):
    s, g = reset_episode(envs["relocate"], get_task("relocate-half"), seed=5)
    u = envs["relocate"].unwrapped
    assert s.shape == (LAYOUTS["relocate"].dim,) and np.allclose(g, 0)  # ball − target → 0
    assert u.data.site_xpos[u.target_obj_site_id][0] < 0  # test half: left half of the table
    s, g = reset_episode(envs["block"], get_task("block-rotz-half"), seed=5)
    assert g[0] < 0 and goal_quantity("block", s).shape == (1,)
    s, g = reset_episode(envs["pen"], get_task("pen-half"), seed=5)
    assert g[0] < 0 and np.allclose(s[36:39], g, atol=1e-6)
    assert abs(goal_difference("block", [math.pi - 0.01], [-math.pi + 0.01])[0] + 0.02) < 1e-9  # wrapped


def test_hammer_half_success_needs_the_nail_stopped_halfway(envs):
    import mujoco

    e = envs["hammer"]
    u = e.unwrapped
    half, full = get_task("hammer-half"), get_task("hammer-full")
    for depth, want_half in ((0.0, False), (0.04, True), (0.05, True), (0.07, False), (0.09, False)):
        u.data.qpos[26] = depth
        mujoco.mj_forward(u.model, u.data)
        assert task_success(half, e, {}) is want_half
    assert task_success(full, e, {"success": True}) and not task_success(full, e, {"success": False})


def test_scripted_relocate_demonstrator_succeeds():
    from dexforge.diffusion.scripted_adroit import collect_relocate_demos

    ds, stats = collect_relocate_demos(3, seed=0, goal_set="train-half")
    assert stats["attempts"] == 3 and stats["kept"] >= 2 and stats["success_rate"] >= 2 / 3
    assert ds.env == "relocate" and ds.states.shape[-1] == 39 and ds.actions.shape[-1] == 30
    assert np.all(np.abs(ds.actions) <= 1.0) and np.all(ds.success)
    final = ds.states[np.arange(len(ds.lengths)), ds.lengths]  # [N, 39]
    assert np.all(np.linalg.norm(final[:, 36:39], axis=-1) < 0.1)  # ball within 10 cm of the target


def _descends(energy, s, steps=5, lr=0.05):
    s = s.clone()
    e0 = float(energy(s).sum())
    for _ in range(steps):
        s = s.detach().requires_grad_(True)
        (g,) = torch.autograd.grad(energy(s).sum(), s)
        s = s - lr * g / g.norm().clamp(min=1e-8)
    return e0, float(energy(s.detach()).sum())


def test_vector_and_yaw_goal_energies_descend():
    gen = torch.Generator().manual_seed(0)
    w = G.GuidanceWeights()
    B, H = 3, 8
    # relocate: two-phase energy with the palm − ball vector read from the state, goal ball − target -> 0
    L = LAYOUTS["relocate"]
    ctx = {"goal": torch.zeros(3), "goal_idx": list(L.goal_idx), "palm": None, "contact": None, "palm_rel": L.palm_rel,
           "obj_idx": list(L.obj), "weights": w}
    s = torch.randn(B, H, L.dim, generator=gen) * 0.1
    e0, e1 = _descends(lambda x: G.contact_guidance({"states": x, "actions": None}, ctx), s)
    assert e1 < e0
    succ = lambda x: G.e_succ(x, list(L.goal_idx), torch.zeros(3))  # noqa: E731
    e0, e1 = _descends(succ, s)
    assert e1 < e0
    # pen: in-hand energy towards a desired axis
    L = LAYOUTS["pen"]
    ctx = {"goal": torch.tensor([-0.6, 0.0, 0.8]), "goal_idx": list(L.goal_idx), "hand": L.hand,
           "obj_idx": list(L.obj), "weights": w}
    s = torch.randn(B, H, L.dim, generator=gen) * 0.3
    e0, e1 = _descends(lambda x: G.inhand_guidance({"states": x, "actions": None}, ctx), s)
    assert e1 < e0
    # block: yaw of the object quaternion towards a goal yaw, wrap-safe
    L = LAYOUTS["block"]
    s = torch.randn(B, H, L.dim, generator=gen) * 0.3
    e0, e1 = _descends(lambda x: G.e_succ(x, list(L.goal_idx), -2.0, kind="yaw"), s)
    assert e1 < e0
    q = torch.zeros(1, 1, L.dim)
    q[..., 57], q[..., 60] = math.cos((math.pi - 0.01) / 2), math.sin((math.pi - 0.01) / 2)
    err = G.goal_error(q, list(L.goal_idx), torch.tensor([-math.pi + 0.01]), kind="yaw")
    assert float(err) < 1e-3  # 0.02 rad apart across the ±π seam


def _tiny_dataset(env: str):
    from dexforge.diffusion.data import TrajectoryDataset

    e = make_env(env, max_episode_steps=30)
    rng = np.random.default_rng(0)
    S, A = [], []
    for ep in range(2):
        from dexforge.diffusion.envs import obs_to_state

        obs, _ = e.reset(seed=ep)
        set_goal(env, e, "train-half", rng)
        obs = e.unwrapped._get_obs()
        st, ac = [obs_to_state(env, obs)], []
        for _ in range(30):
            a = rng.uniform(-0.3, 0.3, e.action_space.shape).astype(np.float32)
            obs, *_ = e.step(a)
            ac.append(a)
            st.append(obs_to_state(env, obs))
        S.append(np.stack(st))
        A.append(np.stack(ac))
    e.close()
    return TrajectoryDataset(env=env, states=np.stack(S), actions=np.stack(A), lengths=np.array([30, 30]),
                             success=np.array([False, False]), source="random")


_ALL = ("ours", "diffuser-inpaint", "decision-diffuser", "diffusion-policy")


@pytest.mark.parametrize("env,task,methods", [("relocate", "relocate-half", _ALL), ("hammer", "hammer-half", _ALL),
                                              ("pen", "pen-half", ("ours", "diffusion-policy")),
                                              ("block", "block-rotz-half", ("ours", "diffuser-inpaint"))])
def test_tiny_train_and_eval_non_door_tasks(tmp_path, env, task, methods):
    from typer.testing import CliRunner

    from dexforge.cli import app
    from dexforge.diffusion.train import TrainConfig, train_all

    torch.set_num_threads(1)
    run = tmp_path / "run"
    run.mkdir()
    cfg = TrainConfig(horizon=8, dim=16, diffusion_steps=20, steps=5, dyn_steps=5, batch=16,
                      methods=("joint", "state", "action"))
    bundle = train_all(_tiny_dataset(env), cfg, out=run, log=lambda m: None)
    assert bundle["goal_dim"] == (3 if env in ("relocate", "pen") else 1)
    r = CliRunner()
    for method in methods:
        res = r.invoke(app, ["diffuse", "eval", str(run), "--task", task, "--method", method, "--seeds", "1",
                             "--steps", "2", "--max-steps", "10", "--json"])
        assert res.exit_code == 0, res.output
        out = json.loads(res.stdout)
        assert out["task"] == task and out["method"] == method and out["episodes"] == 1
        assert 0.0 <= out["success_rate"] <= 1.0 and out["control_hz"] > 0
        assert all(np.isfinite(out["final_goal_values"]))
    res = r.invoke(app, ["diffuse", "eval", str(run), "--task", "door-open-30", "--seeds", "1", "--json"])
    assert res.exit_code != 0 and "trained on" in str(res.exception)  # a relocate/hammer run cannot evaluate door


@pytest.mark.parametrize("env,goal,kind,expect", [
    ("pen", [0.0, 0.6, 0.8], "vector", [0.0, 0.6, 0.8]),
    ("relocate", [0.0, 0.0, 0.0], "vector", [0.0, 0.0, 0.0]),
    ("block", 1.2, "yaw", [math.cos(0.6), 0.0, 0.0, math.sin(0.6)]),
    ("hammer", 0.045, "vector", [0.045]),
])
def test_model_written_guidance_takes_vector_and_yaw_goals(env, goal, kind, expect):
    """The generated guidance code sees ctx['goal'] [B, K] matching its object_idx entries for every env."""
    import torch

    from dexforge.diffusion.codegen import generate_guidance, goal_entries
    from dexforge.diffusion.envs import LAYOUTS
    from dexforge.fm import get_client

    k = len(LAYOUTS[env].goal_idx)
    pctx = {"goal": goal if kind == "yaw" or isinstance(goal, float) else torch.tensor(goal), "goal_kind": kind}
    np.testing.assert_allclose(goal_entries(pctx, k)[0].numpy(), expect, atol=1e-6)
    from dexforge.diffusion.envs import TASKS

    task = next(t for t in TASKS.values() if t.env == env)
    A = 20
    gen = generate_guidance(get_client("heuristic"), task, action_dim=A)
    assert "def guidance_energy" in gen.code
    S = LAYOUTS[env].dim
    states = torch.randn(2, 8, S, requires_grad=True)
    actions = torch.randn(2, 8, A) * 0.2

    class W:
        delta1 = 0.06

    e = gen.fn({"states": states, "actions": actions}, {**pctx, "weights": W()})
    assert e.shape == (2,) and torch.all(torch.isfinite(e))
    (g,) = torch.autograd.grad(e.sum(), [states])
    assert g[..., list(LAYOUTS[env].goal_idx)].abs().sum() > 0  # the goal entries are pulled
