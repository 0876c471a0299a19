"""The exploration noise of a residual stage follows its prior's measured success: a prior that already works
is fine-tuned with a small sigma, one that fails in a fifth of the worlds or more is explored as before."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("rsl_rl")


def test_log_std_drops_only_for_a_prior_that_already_works():
    from dexforge.learn.ppo import PPOConfig
    from dexforge.learn.train import exploration_for_prior

    cfg = PPOConfig(log_std_init=-1.0, learning_rate=3e-4)
    assert exploration_for_prior(cfg, None, 1.0) is cfg  # no prior: unchanged
    for p in (0.0, 0.5, 0.8):  # a prior that fails in 1 of 5 worlds or more is explored as before
        assert exploration_for_prior(cfg, p, 1.0, 0.8).log_std_init == -1.0
    assert math.isclose(exploration_for_prior(cfg, 0.9, 1.0, 0.8).log_std_init, -1.5)
    assert math.isclose(exploration_for_prior(cfg, 1.0, 1.0, 0.8).log_std_init, -2.0)
    assert math.isclose(exploration_for_prior(cfg, 1.0, 0.5, 0.8).log_std_init, -1.5)
    assert math.isclose(exploration_for_prior(cfg, 0.5, 1.0, 0.0).log_std_init, -1.5)  # linear from 0
    assert math.isclose(exploration_for_prior(cfg, 1.7, 1.0, 0.8).log_std_init, -2.0)  # clamped
    assert exploration_for_prior(cfg, 1.0, 0.0).log_std_init == -1.0  # turned off
    out = exploration_for_prior(cfg, 1.0, 2.0)
    assert math.isclose(out.log_std_init, -3.0) and out.learning_rate == cfg.learning_rate  # nothing else moves
    assert cfg.log_std_init == -1.0  # the input config is not modified


@pytest.mark.parametrize(("prior_success", "sigma"), [(1.0, math.exp(-2.0)), (0.9, math.exp(-1.5)), (0.3, math.exp(-1.0))])
def test_rsl_policy_is_built_with_the_chosen_sigma(prior_success, sigma):
    """The chosen log-std reaches rsl-rl's Gaussian: the untrained policy's std is the chosen sigma."""
    import torch
    from tests.test_ppo_vec import PointReach, _cfg

    from dexforge.learn.ppo import _build
    from dexforge.learn.rsl_glue import make_rsl_env
    from dexforge.learn.train import exploration_for_prior

    env = make_rsl_env(PointReach(n=4), normalize_reward=False, gamma=0.95)
    alg = _build(env, exploration_for_prior(_cfg(log_std_init=-1.0), prior_success, 1.0))
    std = torch.exp(alg.actor.state_dict()["distribution.log_std_param"])  # [A]
    assert torch.allclose(std.detach(), torch.full_like(std, sigma), rtol=1e-5), std
