"""The exploration noise of a residual stage follows its prior's measured success: a working prior is
fine-tuned with a small sigma, a failing one is explored with GenDexHand's."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("rsl_rl")


def test_log_std_drops_with_the_prior_success():
    from dexforge.learn.ppo import PPOConfig
    from dexforge.learn.train import exploration_for_prior

    cfg = PPOConfig(log_std_init=-1.0, learning_rate=3e-4)
    assert exploration_for_prior(cfg, None, 1.0) is cfg  # no prior: unchanged
    assert exploration_for_prior(cfg, 0.0, 1.0).log_std_init == -1.0
    assert math.isclose(exploration_for_prior(cfg, 0.5, 1.0).log_std_init, -1.5)
    assert math.isclose(exploration_for_prior(cfg, 1.0, 1.0).log_std_init, -2.0)
    assert math.isclose(exploration_for_prior(cfg, 1.0, 0.5).log_std_init, -1.5)
    assert math.isclose(exploration_for_prior(cfg, 1.7, 1.0).log_std_init, -2.0)  # clamped to [0, 1]
    assert exploration_for_prior(cfg, 1.0, 0.0).log_std_init == -1.0  # turned off
    out = exploration_for_prior(cfg, 0.25, 2.0)
    assert math.isclose(out.log_std_init, -1.5) and out.learning_rate == cfg.learning_rate  # nothing else moves
    assert cfg.log_std_init == -1.0  # the input config is not modified


@pytest.mark.parametrize("prior_success", [1.0, 0.3, 0.0])
def test_rsl_policy_is_built_with_the_chosen_sigma(prior_success):
    """The chosen log-std reaches rsl-rl's Gaussian: the untrained policy's std is exp(-1 - success)."""
    import torch
    from tests.test_ppo_vec import PointReach, _cfg

    from dexforge.learn.ppo import _build
    from dexforge.learn.rsl_glue import make_rsl_env
    from dexforge.learn.train import exploration_for_prior

    env = make_rsl_env(PointReach(n=4), normalize_reward=False, gamma=0.95)
    alg = _build(env, exploration_for_prior(_cfg(log_std_init=-1.0), prior_success, 1.0))
    std = torch.exp(alg.actor.state_dict()["distribution.log_std_param"])  # [A]
    assert torch.allclose(std.detach(), torch.full_like(std, math.exp(-1.0 - prior_success)), rtol=1e-5), std
