"""The PPO's CPU speed measures (``learn.cpu_speed``): the tanh they swap in is tanh, the update-thread choice
follows its timings, and the trained weights do not depend on how many threads the update used."""

from __future__ import annotations

import pytest
import torch

from dexforge.learn.cpu_speed import UpdateThreads, fast_tanh, swap_tanh


def test_fast_tanh_value_and_gradient_match_torch():
    x = torch.linspace(-12.0, 12.0, 20001, dtype=torch.float32)
    assert float((fast_tanh(x) - torch.tanh(x)).abs().max()) < 5e-7
    assert fast_tanh(torch.tensor([0.0])).item() == 0.0
    a = x.clone().requires_grad_(True)
    b = x.clone().requires_grad_(True)
    (fast_tanh(a) * torch.cos(a)).sum().backward()
    (torch.tanh(b) * torch.cos(b)).sum().backward()
    assert float((a.grad - b.grad).abs().max()) < 1e-6


def test_swap_tanh_replaces_only_tanh_and_keeps_the_state_dict():
    shared = torch.nn.Tanh()  # rsl-rl's MLP puts one activation instance after every hidden layer
    net = torch.nn.Sequential(torch.nn.Linear(3, 8), shared, torch.nn.Sequential(torch.nn.Linear(8, 8),
                              torch.nn.Tanh()), torch.nn.Linear(8, 8), shared, torch.nn.ReLU(), torch.nn.Linear(8, 2))
    x = torch.randn(5, 3)
    before, keys = net(x), list(net.state_dict())
    assert swap_tanh(net) == 3
    assert not any(type(m) is torch.nn.Tanh for m in net.modules())
    assert sum(isinstance(m, torch.nn.ReLU) for m in net.modules()) == 1
    assert list(net.state_dict()) == keys
    assert torch.allclose(net(x), before, atol=1e-6)
    assert swap_tanh(net) == 0


def test_update_threads_times_each_candidate_then_keeps_the_faster():
    ch = UpdateThreads(0, max_threads=2, recheck=4)
    assert ch.candidates == [1, 2]
    secs = {1: 0.10, 2: 0.06}
    picked = []
    for _ in range(10):
        n = ch.choose()
        picked.append(n)
        ch.record(n, secs[n])
    # warm-up (not timed), time 1, time 2, then the faster (2), re-timing 1 every 4th update
    assert picked == [1, 1, 2, 2, 1, 2, 2, 2, 1, 2]
    assert ch.seconds == pytest.approx({1: 0.10, 2: 0.06})
    ch.seconds[2] = 0.5  # the load rose: two threads became the slower
    assert ch.choose() == 1
    fixed = UpdateThreads(3, max_threads=2)
    assert fixed.candidates == [3] and {fixed.choose() for _ in range(5)} == {3}


def test_weights_do_not_depend_on_the_update_threads(tmp_path):
    pytest.importorskip("rsl_rl")
    from dexforge.learn.ppo import CHECKPOINT, PPOConfig, train
    from dexforge.learn.scratch import make_task

    weights = []
    for n in (1, 2):
        task = make_task("push", num_envs=64, nthread=1, seed=0)
        cfg = PPOConfig(threads=1, update_threads=n)
        res = train(task, cfg, tmp_path / f"t{n}", total_env_steps=3 * 16 * 64, seed=0, progress=False)
        assert {h["update_threads"] for h in res.history} == {float(n)}
        weights.append(torch.load(tmp_path / f"t{n}" / CHECKPOINT, weights_only=False)["alg"]["actor_state_dict"])
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
