"""Door demonstrations with variety, the steering probe, candidate selection on the dynamics rollout, and
the door benchmark's summary and CLI (tiny budgets, torch threads = 1)."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("diffusers")
pytest.importorskip("gymnasium_robotics")

from dexforge.diffusion.data import DoorVariety, collect_door_demos, door_episode_plan, door_goal_bands  # noqa: E402
from dexforge.diffusion.door_bench import TRAIN_TASK, bars, summarize  # noqa: E402
from dexforge.diffusion.envs import get_task  # noqa: E402
from dexforge.diffusion.planner import PlanConfig, Planner  # noqa: E402
from dexforge.diffusion.steering import denoiser_gain, probe_states, steering_probe  # noqa: E402
from dexforge.diffusion.train import TrainConfig, train_all  # noqa: E402


@pytest.fixture(scope="module")
def released():
    """Four attempts that all lose the grip at 0.4 rad of hinge."""
    torch.set_num_threads(1)
    v = DoorVariety(release_prob=1.0, release_range=(0.4, 0.4), overshoot_prob=0.0, aim_prob=0.0, pause_prob=0.0)
    return collect_door_demos(n_episodes=4, seed=5, variety=v)


@pytest.fixture(scope="module")
def bundle(released):
    ds, _ = released
    cfg = TrainConfig(horizon=8, dim=16, mults=(1, 2), diffusion_steps=20, steps=20, dyn_steps=50, batch=32,
                      methods=("joint",), threads=1)
    return train_all(ds, cfg, log=lambda m: None)


def test_episode_plan_kinds_follow_probabilities():
    rng = np.random.default_rng(0)
    v = DoorVariety(release_prob=0.4, overshoot_prob=0.2, aim_prob=0.2)
    plans = [door_episode_plan(v, 1.57, 0.1, rng) for _ in range(400)]
    kinds = [k for k, _, _ in plans]
    assert 0.32 < kinds.count("release") / 400 < 0.48 and 0.13 < kinds.count("overshoot") / 400 < 0.27
    assert 0.13 < kinds.count("aimed") / 400 < 0.27 and 0.13 < kinds.count("clean") / 400 < 0.27
    for k, target, over in plans:
        assert v.pull_speed[0] <= over["pull_speed"] <= v.pull_speed[1] and over["pause_prob"] == v.pause_prob
        if k == "release":
            assert v.release_range[0] <= over["release_at"] <= v.release_range[1] and abs(target - 1.57) <= 0.1
        elif k == "overshoot":
            assert v.overshoot_range[0] <= target <= v.overshoot_range[1] and "release_at" not in over
        elif k == "aimed":
            assert v.aim_range[0] <= target <= v.aim_range[1] and "release_at" not in over
        else:
            assert abs(target - 1.57) <= 0.1 and "release_at" not in over
    assert door_episode_plan(None, 1.57, 0.0, rng) == ("clean", 1.57, {})


def test_goal_bands_golden():
    bands = door_goal_bands(np.array([0.0, 0.3, 0.5, 1.0, 1.57, 1.8, 2.0]))
    assert bands == {"30": 2, "50": 1, "70": 1, "90": 2, "110": 2, "close": 1}  # bands overlap: 1.8 is in 90 and 110


def test_grip_loss_leaves_the_door_partly_open_and_the_hand_open(released):
    ds, stats = released
    assert stats["attempts_by_kind"] == {"clean": 0, "release": 4, "overshoot": 0, "aimed": 0}
    assert not ds.success.any()  # perturbed attempts are failures of the 90° task, kept with that label
    finals = ds.states[np.arange(len(ds.lengths)), ds.lengths, 28]  # [N] final hinge (state index 28)
    assert stats["kept"] == len(finals) >= 2
    assert np.all((finals > 0.35) & (finals < 1.0)), finals  # released at 0.4 rad, coasted on a little
    # after the release the finger commands are those of an open hand for the rest of the episode
    a_last = ds.actions[0, ds.lengths[0] - 1]
    a_grip = ds.actions[0, 60]  # while unlatching: fingers closed
    assert np.abs(a_last - a_grip).max() > 0.5


def test_steering_probe_reports_goal_and_seed_differences(bundle, released):
    ds, _ = released
    S = probe_states(ds, 0.2, 0.6, 2)
    assert S.shape == (2, 35) and np.all((S[:, 28] >= 0.2) & (S[:, 28] <= 0.6))
    p = Planner(bundle, "ours", cfg=PlanConfig(steps=3, samples=2))
    pairs = [(get_task("door-open-30"), None), (get_task("door-open-90"), None)]
    r = steering_probe(p, pairs, S, seeds=(0, 1), n_exec=4)
    assert r["states"] == 2 and len(r["rolled_by_goal"]) == 2 and len(r["first_action_by_goal"][0]) == 28
    assert r["action_rms_seed"] > 0  # different noise seeds give different plans
    assert np.isfinite(r["rolled_goal_delta"]) and np.isfinite(r["planned_goal_delta"])
    same = steering_probe(p, [pairs[0], pairs[0]], S, seeds=(0, 1), n_exec=4)
    assert same["action_rms_goal"] == 0.0  # same goal, same seed: identical plans (deterministic sampling)
    with pytest.raises(ValueError):
        probe_states(ds, 5.0, 6.0, 2)


def test_select_rollout_scores_the_rolled_actions(bundle, released):
    ds, _ = released
    s0 = ds.states[0, 100]
    task = get_task("door-open-30")
    picks = []
    for sel in (0, 4):
        p = Planner(bundle, "ours", cfg=PlanConfig(steps=3, samples=6, select_rollout=sel))
        a, _ = p.plan(s0, task, generator=torch.Generator().manual_seed(0))
        picks.append(a)
    assert picks[0].shape == picks[1].shape == (8, 28)
    assert np.all(np.abs(picks[1]) <= 1.0)


def test_summarize_counts_every_goal_but_90_as_unseen():
    tasks = ("door-open-30", "door-open-90", "door-open-110", "door-close")
    rates = {"ours": (0.5, 1.0, 0.2, 0.0), "diffuser-guided": (0.1, 0.0, 0.0, 0.2)}
    cells = [{"task": t, "method": m, "success_rate": r, "success_std_over_tries": 0.0, "steps": 100,
              "wall_s": 4.0, "ghost_l2": 2.0} for m, rr in rates.items() for t, r in zip(tasks, rr, strict=True)]
    s = summarize(cells, list(rates), tasks)
    assert TRAIN_TASK == "door-open-90"
    assert s["unseen_avg"]["ours"] == pytest.approx(0.7 / 3) and s["unseen_avg"]["diffuser-guided"] == pytest.approx(0.1)
    assert s["avg"]["ours"] == pytest.approx(1.7 / 4) and s["control_hz"]["ours"] == pytest.approx(25.0)
    b = bars(s)
    assert b == {"ours_unseen_ge_0.30": False, "margin_ge_0.15": False, "ours_hz_ge_10": True}


def test_bench_door_quick_cli_tiny_and_resumes(tmp_path):
    from typer.testing import CliRunner

    from dexforge.cli import app

    torch.set_num_threads(1)
    out = tmp_path / "bench"
    args = ["diffuse", "bench", "door", "--quick", "--out", str(out), "--episodes", "3", "--steps", "4",
            "--seeds", "1", "--max-steps", "6", "--horizon", "8", "--dim", "16", "--dyn-steps", "10",
            "--dyn-noise", "3", "--json"]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    rec = json.loads(r.stdout)
    assert set(rec["success_rate"]) == {"ours", "diffuser-guided"}
    assert len(rec["success_rate"]["ours"]) == 6 and set(rec["unseen_avg"]) == {"ours", "diffuser-guided"}
    assert rec["control_hz"]["ours"] > 0 and set(rec["bars"]) == {"ours_unseen_ge_0.30", "margin_ge_0.15",
                                                                    "ours_hz_ge_10"}
    assert (out / "demos" / "demos.npz").exists() and (out / "run" / "model.pt").exists()
    r2 = CliRunner().invoke(app, args)  # resumes: nothing left to do, same record
    assert r2.exit_code == 0, r2.output
    rec2 = json.loads(r2.stdout)
    assert rec2["success_rate"] == rec["success_rate"]
    saved = json.loads((out / "bench.json").read_text())
    assert len(saved["cells"]) == 12  # no cell evaluated twice
    assert (out / "demos" / "dyn_extra.npz").exists() and saved["train_stats"]["dyn_extra_transitions"] >= 3 * 6
    bad = CliRunner().invoke(app, ["diffuse", "bench", "pen", "--quick", "--out", str(tmp_path / "x")])
    assert bad.exit_code != 0


def test_hesitation_pause_holds_the_door_where_it_is():
    torch.set_num_threads(1)
    v = DoorVariety(release_prob=0.0, overshoot_prob=0.0, aim_prob=0.0, pause_prob=1.0, pull_speed=(0.05, 0.05))
    ds, _ = collect_door_demos(n_episodes=2, seed=5, variety=v, keep_failures=True, script={"pause_steps": (500, 500)})
    held = ds.states[np.arange(2), ds.lengths, 28]  # [2] final hinge: a pause from the first pulling step on
    free, _ = collect_door_demos(n_episodes=2, seed=5, keep_failures=True)  # same placements, no perturbation
    opened = free.states[np.arange(2), free.lengths, 28]
    assert np.all(held < 0.3) and np.all(opened > 1.0), (held, opened)


def test_gradient_proportional_action_step_is_small_for_weak_gradients_and_clipped():
    from dexforge.diffusion.planner import guidance_step

    g = torch.zeros(2, 4, 5)  # [B, H, A + S] with A = 2
    g[0, :, :2], g[1, :, :2] = 1e-3, 10.0  # weak / strong action gradient
    g[..., 2:] = 3.0
    st = guidance_step(g, split=2, action_lr=20.0)
    rms_a = st[..., :2].pow(2).mean((1, 2)).sqrt()  # [B]
    assert rms_a[0] == pytest.approx(0.02) and rms_a[1] == pytest.approx(1.0)  # 20 * 1e-3; clipped at unit RMS
    assert st[..., 2:].pow(2).mean((1, 2)).sqrt() == pytest.approx(torch.ones(2))  # states: unit RMS
    fixed = guidance_step(g, split=2)
    assert fixed[0, :, :2].pow(2).mean().sqrt() == pytest.approx(1.0)  # block norm blows the weak one up


def test_aimed_attempt_opens_to_its_partial_target_and_holds():
    torch.set_num_threads(1)
    v = DoorVariety(release_prob=0.0, overshoot_prob=0.0, aim_prob=1.0, aim_range=(0.7, 0.7), pause_prob=0.0)
    ds, stats = collect_door_demos(n_episodes=2, seed=5, variety=v)
    assert stats["attempts_by_kind"]["aimed"] == 2 and not ds.success.any()  # failures of the 90° task
    finals = ds.states[np.arange(len(ds.lengths)), ds.lengths, 28]  # [N] final hinge
    assert len(finals) >= 1 and np.all(np.abs(finals - 0.7) < 0.1), finals


class _Echo(torch.nn.Module):
    """Stand-in denoiser: x0 estimate = its input times ``k``."""

    def __init__(self, k: float):
        super().__init__()
        self.k = k

    def forward(self, x, t, cond=None):
        return self.k * x


def test_denoiser_gain_is_one_for_an_input_echo_and_zero_for_an_s0_only_net(bundle, released):
    ds, _ = released
    S, A, _ = ds.windows(8)
    p = Planner(bundle, "ours")
    for k in (1.0, 0.0):
        p.net = _Echo(k)
        g = denoiser_gain(p, S[:6], A[:6], ts=(1, 10))
        assert set(g) == {1, 10}
        for row in g.values():
            assert row["actions"] == pytest.approx(k, abs=1e-5) and row["states"] == pytest.approx(k, abs=1e-5)


def test_joint_model_without_state_condition_trains_and_plans(released):
    ds, _ = released
    cfg = TrainConfig(horizon=8, dim=16, mults=(1, 2), diffusion_steps=20, steps=5, dyn_steps=5, batch=16,
                      methods=("joint",), threads=1, joint_state_cond=False)
    b = train_all(ds, cfg, log=lambda m: None)
    assert not any(k.startswith("c_mlp") for k in b["models"]["joint"])  # no s_0 embedding
    p = Planner(b, "ours", cfg=PlanConfig(steps=2, samples=2))
    assert p.net.cond_dim == 0
    s0 = ds.states[0, 50]
    acts, states = p.plan(s0, get_task("door-open-30"), generator=torch.Generator().manual_seed(0))
    assert acts.shape == (8, ds.action_dim) and np.allclose(states[0], s0, atol=1e-4)  # s_0 inpainted


def test_v_prediction_trains_and_every_parametrization_recovers_x0(bundle, released):
    ds, _ = released
    cfg = TrainConfig(horizon=8, dim=16, mults=(1, 2), diffusion_steps=20, steps=5, dyn_steps=5, batch=16,
                      methods=("joint",), threads=1, prediction="v")
    b = train_all(ds, cfg, log=lambda m: None)
    assert np.isfinite(b["stats"]["joint_loss"])
    p = Planner(b, "ours", cfg=PlanConfig(steps=2, samples=2))
    acts, _ = p.plan(ds.states[0, 50], get_task("door-open-30"), generator=torch.Generator().manual_seed(0))
    assert acts.shape == (8, ds.action_dim) and np.all(np.abs(acts) <= 1)
    g = torch.Generator().manual_seed(1)
    x0, eps, ab = torch.randn(2, 8, 5, generator=g), torch.randn(2, 8, 5, generator=g), torch.tensor(0.3)
    xt = ab.sqrt() * x0 + (1 - ab).sqrt() * eps
    targets = {"sample": x0, "epsilon": eps, "v": ab.sqrt() * eps - (1 - ab).sqrt() * x0}
    for pred, out in targets.items():
        p.prediction = pred
        assert torch.allclose(p.x0_estimate(out, xt, ab), x0, atol=1e-5), pred


def test_contact_features_scale_the_handle_placement_and_reach_the_net(bundle, released):
    from dexforge.diffusion.train import contact_features, fit_contact_features

    ds, _ = released
    st = fit_contact_features("door", ds.states[:, 0])
    assert st["idx"] == [32, 33, 34]  # the handle's xyz in the door state
    f = contact_features(st, torch.as_tensor(ds.states[:, 0], dtype=torch.float32))  # [N, 3]
    assert torch.allclose(f.mean(0), torch.zeros(3), atol=1e-4)  # centred on the demos' placements
    assert torch.all((f.std(0, unbiased=False) - 1).abs() < 1e-3)  # unit spread over them
    far = torch.as_tensor(ds.states[0, 0], dtype=torch.float32).clone()
    far[32:35] += 1.0  # a metre off: clipped
    assert torch.all(contact_features(st, far) == 4.0)
    assert fit_contact_features("pen", np.zeros((3, 10))) is None
    assert contact_features(None, far).shape == (0,)
    # the trained bundle carries the stats and the joint net's condition is s_0 (35) + the placement (3)
    assert bundle["contact_stats"]["idx"] == [32, 33, 34]
    p = Planner(bundle, "ours", cfg=PlanConfig(steps=2, samples=1))
    assert p.net.cond_dim == 35 + 3
    seen = []
    net = p.net
    p.net = lambda x, t, c: (seen.append(c.clone()), net(x, t, c))[1]
    s = ds.states[0, 0].copy()
    p.plan(s, get_task("door-open-30"), generator=torch.Generator().manual_seed(0))
    s[33] += 0.03  # the same start with the handle 3 cm further: only the placement features change much
    p.plan(s, get_task("door-open-30"), generator=torch.Generator().manual_seed(0))
    d = (seen[-1] - seen[0])[0]  # [38]
    assert d[35:].abs().max() > 3 * d[:35].abs().max() > 0


def test_goal_conditioned_joint_model_plans_with_cfg_on_the_goal(released):
    ds, _ = released
    cfg = TrainConfig(horizon=8, dim=16, mults=(1, 2), diffusion_steps=20, steps=5, dyn_steps=5, batch=16,
                      methods=("joint",), threads=1, joint_goal_cond=True, lr_final=0.1)
    b = train_all(ds, cfg, log=lambda m: None)
    p = Planner(b, "ours", cfg=PlanConfig(steps=2, samples=1, guide_scale=0.0))
    assert p.joint_goal_cond and p.net.cond_dim == 35 + 3 + 2  # s_0, handle placement, (goal difference, keep)
    seen = []
    net = p.net
    p.net = lambda x, t, c: (seen.append(c.clone()), net(x, t, c))[1]
    s0 = ds.states[0, 50]
    acts, states = p.plan(s0, get_task("door-open-30"), generator=torch.Generator().manual_seed(0))
    assert acts.shape == (8, ds.action_dim) and np.allclose(states[0], s0, atol=1e-4)
    cond, uncond = seen[0][0], seen[1][0]  # CFG: the conditional and the unconditional call per step
    assert cond[-1] == 1 and uncond[-1] == 0 and uncond[-2] == 0
    assert cond[-2] == pytest.approx(np.radians(30) - s0[28], abs=1e-5)  # goal minus the current hinge


def test_lr_schedule_warms_up_then_decays_to_lr_final():
    from dexforge.diffusion.train import lr_factor

    c = TrainConfig(steps=1000, warmup=100, lr_final=0.05)
    assert lr_factor(0, c) == pytest.approx(0.01) and lr_factor(99, c) == pytest.approx(1.0)
    assert lr_factor(100, c) == pytest.approx(1.0) and lr_factor(550, c) == pytest.approx(0.525)
    assert lr_factor(1000, c) == pytest.approx(0.05) and lr_factor(5000, c) == pytest.approx(0.05)
    assert lr_factor(700, TrainConfig(steps=1000, warmup=100, lr_final=1.0)) == 1.0  # lr_final 1: constant


def test_plan_config_replan_sets_the_executed_actions_per_plan(bundle):
    from dataclasses import replace

    from dexforge.diffusion.evaluate import evaluate

    task = replace(get_task("door-open-30"), episode_steps=8)
    for replan, plans in ((0, 2), (2, 4), (4, 2)):  # 0: the task's 8, capped at H - 1 = 7: 7 + 1 steps
        p = Planner(bundle, "ours", cfg=PlanConfig(steps=1, samples=1, replan=replan))
        calls: list = []

        def counted(*a, _orig=p.plan, _calls=calls, **k):
            _calls.append(1)
            return _orig(*a, **k)

        p.plan = counted
        r = evaluate(p, task, seeds=1)
        assert r["steps"] == 8 and len(calls) == plans
