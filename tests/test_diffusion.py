"""DexHandDiff planning: dynamics model, guidance terms, inpainting, tiny train-and-sample, sandboxed
model-written guidance, Minari loading and the Shadow-hand shim. Tiny budgets (torch threads = 1)."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("diffusers")
pytest.importorskip("gymnasium_robotics")

from dexforge.diffusion import guidance as G  # noqa: E402
from dexforge.diffusion.data import TrajectoryDataset, collect_door_demos  # noqa: E402
from dexforge.diffusion.envs import LAYOUTS, get_task  # noqa: E402
from dexforge.diffusion.model import DynamicsModel  # noqa: E402
from dexforge.diffusion.planner import METHODS, PlanConfig, Planner  # noqa: E402
from dexforge.diffusion.train import Normalizer, TrainConfig, train_all  # noqa: E402
from dexforge.errors import ConfigError  # noqa: E402


@pytest.fixture(scope="module")
def demos():
    torch.set_num_threads(1)
    ds, stats = collect_door_demos(n_episodes=8, seed=3, goal_jitter=0.05, tol=0.25, hold_steps=1)  # the task bar
    return ds, stats


@pytest.fixture(scope="module")
def bundle(demos):
    ds, _ = demos
    cfg = TrainConfig(horizon=8, dim=16, mults=(1, 2), diffusion_steps=20, steps=60, dyn_steps=400, batch=32, threads=1)
    return train_all(ds, cfg, log=lambda m: None)


def test_demos_have_consistent_shapes(demos):
    ds, stats = demos
    assert ds.states.shape[0] == ds.actions.shape[0] == len(ds.lengths) == stats["kept"] >= 4
    assert np.all(ds.success)
    assert ds.states.shape[1] == ds.actions.shape[1] + 1
    assert ds.state_dim == LAYOUTS["door"].dim and ds.action_dim == 28
    assert 0.0 <= stats["success_rate"] <= 1.0 and stats["attempts"] == 8
    assert np.all(np.abs(ds.actions) <= 1.0)


def test_dataset_roundtrip(tmp_path, demos):
    ds, _ = demos
    ds.save(tmp_path / "demos.npz")
    back = TrajectoryDataset.load(tmp_path)
    np.testing.assert_array_equal(back.states, ds.states)
    assert back.env == "door"
    with pytest.raises(ConfigError):
        TrajectoryDataset.load(tmp_path / "missing")


def test_dynamics_beats_constant_state_predictor(demos):
    """Train T on all but 2 episodes, compare with s' = s on the 2 held-out ones (normalized MSE)."""
    ds, _ = demos
    torch.manual_seed(0)
    sn = Normalizer.fit(ds.states)

    def trans(eps):
        s = np.concatenate([ds.states[i, : ds.lengths[i]] for i in eps])
        a = np.concatenate([ds.actions[i, : ds.lengths[i]] for i in eps])
        s2 = np.concatenate([ds.states[i, 1 : ds.lengths[i] + 1] for i in eps])
        return sn.norm(torch.as_tensor(s)), torch.as_tensor(a), sn.norm(torch.as_tensor(s2))

    n = len(ds.lengths)
    s, a, s2 = trans(range(n - 2))
    hs, ha, hs2 = trans([n - 2, n - 1])
    dyn = DynamicsModel(ds.state_dim, ds.action_dim, hidden=128)
    dyn.fit_scale(s, s2)
    opt = torch.optim.Adam(dyn.parameters(), lr=1e-3)
    for _ in range(400):
        b = torch.randint(0, len(s), (256,))
        loss = (((dyn(s[b], a[b]) - s2[b]) / dyn.scale) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        model_err = float(((dyn(hs, ha) - hs2) ** 2).mean())
    const_err = float(((hs - hs2) ** 2).mean())
    assert model_err < 0.8 * const_err, (model_err, const_err)


def _ctx(goal=0.5):
    L = LAYOUTS["door"]
    return {"goal": goal, "goal_idx": L.goal_idx[0], "palm": L.palm, "contact": L.contact,
            "obj_idx": list(L.obj) + list(L.goal_idx), "hand": L.hand, "weights": G.GuidanceWeights()}


def _rand_states(B=3, H=8, seed=0):
    g = torch.Generator().manual_seed(seed)
    s = torch.randn(B, H, LAYOUTS["door"].dim, generator=g) * 0.1
    s[..., 32:35] = s[..., 29:32] + 0.05 * torch.randn(B, H, 3, generator=g)  # handle near the palm
    s[..., 28] = torch.linspace(0, 1.5, H)[None] + 0.3 * torch.randn(B, H, generator=g)  # jumpy hinge
    return s


@pytest.mark.parametrize("term", ["align", "succ", "penalty", "dyn", "finger"])
def test_each_guidance_term_gradient_step_lowers_energy(term):
    ctx, w = _ctx(), G.GuidanceWeights()
    s = _rand_states()
    if term == "finger":  # nearly frozen fingers: the activity term is active
        s[..., 0:27] = 0.2 + 0.002 * torch.arange(8.0)[None, :, None] * torch.rand(3, 1, 27)
    a = torch.randn(3, 8, 28) * 0.3
    dyn = DynamicsModel(35, 28, hidden=32)
    std = torch.ones(35)

    def energy(s, a):
        if term == "align":
            return G.e_align(s, ctx["palm"], ctx["contact"], G.phase_mask(s, ctx["palm"], ctx["contact"], w))
        if term == "succ":
            return G.e_succ(s, ctx["goal_idx"], ctx["goal"])
        if term == "penalty":
            return G.e_penalty(s, ctx["obj_idx"], w.delta2)
        if term == "dyn":
            return G.e_dyn(s, a, dyn, std)
        return G.e_finger(s, ctx["hand"], w.delta3)

    s.requires_grad_(True)
    a.requires_grad_(True)
    e0 = energy(s, a)
    assert e0.shape == (3,) and torch.all(e0 > 0)
    gs, ga = torch.autograd.grad(e0.sum(), [s, a], allow_unused=True)
    lr = 1e-3
    s1 = s - lr * gs / (gs.norm() + 1e-12)
    a1 = a - lr * ga / (ga.norm() + 1e-12) if ga is not None else a
    e1 = energy(s1, a1)
    assert torch.all(e1 < e0), (term, e0, e1)


def test_phase_mask_switches_on_contact():
    w = G.GuidanceWeights()
    s = torch.zeros(1, 2, 35)
    s[0, 1, 32] = 0.3  # second step: handle 30 cm away from the palm
    m = G.phase_mask(s, (29, 32), (32, 35), w)
    assert m[0, 0] > 0.95 and m[0, 1] < 0.05


def test_inpainting_fixes_goal_and_start_states_exactly(bundle, demos):
    ds, _ = demos
    task = get_task("door-open-30")
    p = Planner(bundle, "diffuser-inpaint", cfg=PlanConfig(steps=4))
    s0 = ds.states[0, 10]
    acts, pred = p.plan(s0, task, generator=torch.Generator().manual_seed(0))
    assert acts is None and pred.shape == (8, 35)
    assert pred[-1, 28] == pytest.approx(task.goal, abs=1e-5)
    np.testing.assert_allclose(pred[0], s0, atol=1e-5)


@pytest.mark.parametrize("method", METHODS)
def test_tiny_train_and_sample_shapes_finite(bundle, demos, method):
    ds, _ = demos
    p = Planner(bundle, method, cfg=PlanConfig(steps=3, samples=2, guide_iters=1))
    acts, pred = p.plan(ds.states[1, 0], get_task("door-open-50"), generator=torch.Generator().manual_seed(1))
    if method in ("ours", "diffusion-policy"):
        assert acts.shape == (8, 28) and np.all(np.isfinite(acts)) and np.all(np.abs(acts) <= 1)
    if method != "diffusion-policy":
        assert pred.shape == (8, 35) and np.all(np.isfinite(pred))
        np.testing.assert_allclose(pred[0], ds.states[1, 0], atol=1e-4)
    if acts is None:
        a = p.inverse_action(pred[0], pred[1])
        assert a.shape == (28,) and np.all(np.isfinite(a))


def test_guided_sampling_moves_hinge_toward_goal(bundle, demos):
    """With strong goal guidance the planned hinge ends closer to the goal than without guidance."""
    ds, _ = demos
    s0 = ds.states[2, 60]
    task = get_task("door-open-110")
    gen = lambda: torch.Generator().manual_seed(5)  # noqa: E731
    free = Planner(bundle, "diffuser-inpaint", cfg=PlanConfig(steps=4))
    free.method = "diffuser-free"  # no inpainted goal, no guidance
    _, p_free = Planner.plan(free, s0, task, generator=gen())
    guided = Planner(bundle, "diffuser-guided", cfg=PlanConfig(steps=4, samples=1, guide_scale=0.3, guide_iters=3))
    _, p_g = guided.plan(s0, task, generator=gen())
    assert abs(p_g[-1, 28] - task.goal) < abs(p_free[-1, 28] - task.goal)


def test_unknown_method_and_task_raise(bundle):
    with pytest.raises(ConfigError):
        Planner(bundle, "nope")
    with pytest.raises(ConfigError):
        get_task("door-open-45")


def test_model_written_guidance_goes_through_sandbox(bundle):
    pytest.importorskip("dexforge.sandbox")
    from dexforge.diffusion.codegen import generate_guidance, make_adapter, traj_layout
    from dexforge.fm import get_client
    from dexforge.sandbox import SandboxRejection, accept_program, compile_program

    client = get_client("heuristic")
    task = get_task("door-open-30")
    gen = generate_guidance(client, task, action_dim=28)
    assert "def guidance_energy" in gen.code and "5. Task" in gen.task_prompt
    p = Planner(bundle, "ours", cfg=PlanConfig(steps=2, samples=2, guide_iters=1), guidance_fn=gen.fn)
    ctx = p.context(task)
    s = _rand_states(B=2).requires_grad_(True)
    a = (torch.randn(2, 8, 28) * 0.2).requires_grad_(True)
    e = gen.fn({"states": s, "actions": a}, ctx)
    assert e.shape == (2,) and torch.all(torch.isfinite(e))
    gs, ga = torch.autograd.grad(e.sum(), [s, a])
    assert gs.abs().sum() > 0 and ga.abs().sum() > 0  # dynamics term reaches the actions
    # code that cuts the gradient is rejected by the sandbox, with a reason fit for feedback
    bad = gen.code.replace("return energy", "return energy.detach()")
    with pytest.raises(SandboxRejection):
        accept_program(bad, "guidance")
    escape = "import os\n\ndef guidance_energy(traj, ctx):\n    os.system('true')\n    return traj.sum((1, 2))\n"
    with pytest.raises(SandboxRejection):
        accept_program(escape, "guidance")
    fn = make_adapter(compile_program(gen.code, "guidance"), traj_layout("door", 28))
    assert torch.allclose(fn({"states": s, "actions": a}, ctx), e)


def test_minari_loader_on_tiny_local_dataset(tmp_path, monkeypatch):
    minari = pytest.importorskip("minari")
    from minari.data_collector import EpisodeBuffer

    from dexforge.diffusion.data import load_minari
    from dexforge.diffusion.envs import make_env

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    env = make_env("door", max_episode_steps=5)
    bufs = []
    rng = np.random.default_rng(0)
    for ep in range(2):
        obs, _ = env.reset(seed=ep)
        o, a, r, te, tr = [obs], [], [], [], []
        for _ in range(5):
            act = rng.uniform(-1, 1, 28).astype(np.float32)
            obs, rew, term, trunc, _ = env.step(act)
            o.append(obs)
            a.append(act)
            r.append(rew)
            te.append(term)
            tr.append(trunc)
        bufs.append(EpisodeBuffer(id=ep, observations=np.stack(o), actions=np.stack(a), rewards=np.array(r),
                                  terminations=np.array(te), truncations=np.array(tr)))
    minari.create_dataset_from_buffers("test/door/tiny-v0", bufs, env=env, algorithm_name="random")
    ds = load_minari("test/door/tiny-v0", "door", root=tmp_path)
    assert ds.states.shape == (2, 6, 35) and ds.actions.shape == (2, 5, 28)
    assert ds.source == "minari:test/door/tiny-v0"
    with pytest.raises(ConfigError):
        load_minari("test/door/absent-v0", "door", root=tmp_path)


def test_block_env_shim_makes_rotate_z_usable():
    from dexforge.diffusion.envs import make_env, obs_to_state

    env = make_env("block", max_episode_steps=3)
    obs, _ = env.reset(seed=0)
    s = obs_to_state("block", obs)
    assert s.shape == (61,) and np.all(np.isfinite(s))
    obs, *_ = env.step(env.action_space.sample())
    env.close()


def test_guidance_energies_golden_values():
    """Hand-computed values: ramped goal error, jump penalty above δ2, alignment scale."""
    s = torch.zeros(1, 3, 35)
    assert float(G.e_succ(s, 28, 1.0)) == pytest.approx((0.2 + 0.6 + 1.0) / 3)  # ramp 0.2..1, err 1
    assert float(G.e_succ(s, 28, 1.0, ramp=False)) == pytest.approx(1.0)
    s[0, 1:, 28] = 0.16  # one jump of 0.16 rad, δ2 = 0.06 -> relu(0.10)² / 0.06² over 2 steps
    assert float(G.e_penalty(s, [28], 0.06)) == pytest.approx((0.1**2 / 0.06**2) / 2, rel=1e-4)
    s = torch.zeros(1, 2, 35)
    s[0, :, 32] = 0.1  # handle 10 cm from the palm: |d|²/0.01 = 1, weighted by 1 - sigmoid((0.06 - 0.1)/0.015)
    m = G.phase_mask(s, (29, 32), (32, 35), G.GuidanceWeights())
    expect = 1.0 - 1.0 / (1.0 + np.exp(0.04 / 0.015))
    assert float(G.e_align(s, (29, 32), (32, 35), m)) == pytest.approx(expect, rel=1e-4)


def test_bundle_normalizes_actions_and_states(bundle, demos):
    ds, _ = demos
    flat = ds.actions.reshape(-1, ds.action_dim)
    np.testing.assert_allclose(bundle["anorm"]["mean"], flat.mean(0), atol=1e-5)
    assert np.all(bundle["anorm"]["std"] >= 1e-2) and np.all(bundle["snorm"]["std"] >= 1e-2)
    assert bundle["config"]["prediction"] == "sample" and set(bundle["models"]) == {"joint", "state", "action"}
    assert bundle["stats"]["joint_steps"] == 60


def test_epsilon_prediction_and_time_cap(demos):
    ds, _ = demos
    cfg = TrainConfig(horizon=8, dim=16, diffusion_steps=20, steps=100_000, max_seconds=1.0, dyn_steps=5,
                      batch=8, prediction="epsilon", methods=("joint",), warmup=1, action_weight=4.0)
    b = train_all(ds, cfg, log=lambda m: None)
    assert 1 <= b["stats"]["joint_steps"] < 100_000  # stopped by the wall-clock cap
    p = Planner(b, "ours", cfg=PlanConfig(steps=3, samples=2, guide_iters=1))
    acts, pred = p.plan(ds.states[0, 0], get_task("door-open-90"), generator=torch.Generator().manual_seed(0))
    assert acts.shape == (8, 28) and np.all(np.isfinite(acts)) and np.all(np.isfinite(pred))
    with pytest.raises(ValueError):
        train_all(ds, TrainConfig(prediction="x0", methods=("joint",), dyn_steps=1), log=lambda m: None)


def test_guidance_step_block_norm_gives_unit_rms_per_block():
    from dexforge.diffusion.planner import guidance_step

    g = torch.randn(2, 8, 10)
    g[..., :4] *= 1e-3  # actions get almost no gradient (the state terms dominate)
    whole = guidance_step(g)
    per = guidance_step(g, split=4)
    rms = lambda x: x.flatten(1).pow(2).mean(1).sqrt()  # noqa: E731
    assert torch.allclose(rms(whole), torch.ones(2), atol=1e-5)
    assert torch.allclose(rms(per[..., :4]), torch.ones(2), atol=1e-5)
    assert torch.allclose(rms(per[..., 4:]), torch.ones(2), atol=1e-5)
    assert rms(whole[..., :4]).max() < 0.01  # without the split the actions hardly move


def test_rollout_energy_sends_the_goal_gradient_to_the_actions(bundle):
    """With the dynamics weight 0, the plain energy's gradient never reaches the actions; scored on a learned
    dynamics rollout, the goal term moves them."""
    p = Planner(bundle, "ours", cfg=PlanConfig(rollout_steps=4))
    ctx = p.context(get_task("door-open-30"))
    ctx["weights"] = G.GuidanceWeights(dyn=0.0)
    s = _rand_states(B=2)
    s[..., 29:32] = s[..., 32:35]  # palm on the handle: the post-contact goal phase
    a = (torch.randn(2, 8, 28) * 0.2).requires_grad_(True)
    plain = G.contact_guidance({"states": s, "actions": a}, ctx)
    g_plain = torch.autograd.grad(plain.sum(), a, allow_unused=True)[0] if plain.requires_grad else None
    assert g_plain is None or g_plain.abs().sum() == 0
    e = p.energy_fn()({"states": s, "actions": a}, ctx)
    (ga,) = torch.autograd.grad(e.sum(), a)
    assert e.shape == (2,) and torch.all(torch.isfinite(e))
    assert ga[:, :4].abs().sum() > 0 and ga[:, 4:].abs().sum() == 0  # only the rolled-out actions
