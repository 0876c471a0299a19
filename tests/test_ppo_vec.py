"""The batched PPO (rsl-rl glue) on a pure-torch VecTask: it learns, seeds are deterministic, resume continues,
checkpoints load as policies, the return normalizer matches its formula, and contract breaks are named."""

from __future__ import annotations

import json

import pytest
import torch

pytest.importorskip("rsl_rl")


class PointReach:
    """A 2-D point that moves by 0.1 * action toward a random goal; success within 0.1."""

    device = "cpu"

    def __init__(self, n=32, seed=0):
        self.num_envs, self.num_obs, self.num_actions, self.max_episode_length = n, 4, 2, 20
        self.gen = torch.Generator().manual_seed(seed)

    def _sample(self, k):
        return torch.rand(k, 2, generator=self.gen) * 2 - 1

    def reset(self):
        self.p, self.goal = self._sample(self.num_envs), self._sample(self.num_envs)
        self.t = torch.zeros(self.num_envs, dtype=torch.long)
        return torch.cat([self.p, self.goal - self.p], 1)

    def step(self, a):
        self.p = (self.p + 0.1 * a).clamp(-1.5, 1.5)
        self.t += 1
        d = (self.p - self.goal).norm(dim=1)
        success = d < 0.1
        time_outs = (self.t >= self.max_episode_length) & ~success
        dones = success | time_outs
        rew = -d + 5.0 * success
        k = int(dones.sum())
        if k:
            self.p[dones], self.goal[dones], self.t[dones] = self._sample(k), self._sample(k), 0
        obs = torch.cat([self.p, self.goal - self.p], 1)
        return obs, rew, dones, {"time_outs": time_outs, "success": success, "terms": {"dist": d}}


def _cfg(**kw):
    from dexforge.learn.ppo import PPOConfig

    base = dict(learning_rate=3e-3, gamma=0.95, n_steps=10, batch_size=160, n_epochs=4, net_arch=[32, 32],
                ent_coef=0.0, log_std_init=-0.5, threads=1)
    return PPOConfig(**{**base, **kw})


def test_ppo_learns_point_reach(tmp_path):
    from dexforge.learn.ppo import load_policy, train
    from dexforge.learn.vec_eval import evaluate, zero_actions

    task = PointReach()
    res = train(task, _cfg(), tmp_path / "run", total_env_steps=16000, seed=0, progress=False)
    assert res.env_steps == 16000 and res.new_env_steps == 16000
    assert any("reward/dist" in h for h in res.history)
    pol = load_policy(tmp_path / "run")
    before = evaluate(PointReach(64, seed=7), zero_actions(PointReach(64))).success_rate
    after = evaluate(PointReach(64, seed=7), pol).success_rate
    assert after >= 0.8 and after > before + 0.5, (before, after)
    tb = list((tmp_path / "run" / "tb").glob("events.*"))
    assert tb, "TensorBoard scalars were not written"


def test_same_seed_same_weights_and_resume(tmp_path):
    from dexforge.learn.ppo import CHECKPOINT, train

    a = train(PointReach(), _cfg(), tmp_path / "a", total_env_steps=640, seed=3, progress=False)
    b = train(PointReach(), _cfg(), tmp_path / "b", total_env_steps=640, seed=3, progress=False)
    wa = torch.load(tmp_path / "a" / CHECKPOINT, weights_only=False)["alg"]["actor_state_dict"]
    wb = torch.load(tmp_path / "b" / CHECKPOINT, weights_only=False)["alg"]["actor_state_dict"]
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert a.history[-1]["reward/total"] == b.history[-1]["reward/total"]
    more = train(PointReach(), _cfg(), tmp_path / "a", total_env_steps=1600, seed=3, progress=False, resume=True)
    assert more.env_steps == 1600 and more.new_env_steps == 960
    meta = json.loads((tmp_path / "a" / "training.json").read_text())
    assert meta["env_steps"] == 1600 and len(meta["history"]) == 5
    idle = train(PointReach(), _cfg(), tmp_path / "a", total_env_steps=1600, seed=3, progress=False, resume=True)
    assert idle.new_env_steps == 0


def test_progress_lines_when_not_a_terminal(tmp_path, capsys):
    from dexforge.learn.ppo import train

    train(PointReach(), _cfg(), tmp_path / "p", total_env_steps=960, seed=0, progress=True)
    err = capsys.readouterr().err
    assert "ppo 960/960 env steps (100 %)" in err


def test_load_policy_shapes_and_missing_dir(tmp_path):
    from dexforge.errors import ConfigError
    from dexforge.learn.ppo import load_policy, train

    train(PointReach(), _cfg(net_arch=[16]), tmp_path / "r", total_env_steps=320, seed=0, progress=False)
    pol = load_policy(tmp_path / "r")
    out = pol(torch.randn(5, 4) * 100)
    assert out.shape == (5, 2) and out.abs().max() <= 1.0
    with pytest.raises(ConfigError, match="no trained policy"):
        load_policy(tmp_path / "nothing")


def test_return_normalizer_matches_running_variance():
    from dexforge.learn.rsl_glue import ReturnNormalizer

    norm = ReturnNormalizer(2, gamma=0.5, clip=100.0, eps=0.0)
    r1, r2 = torch.tensor([1.0, 3.0]), torch.tensor([2.0, 2.0])
    norm.scale(r1, torch.tensor([False, True]))  # returns [1, 3]; world 1 resets
    out = norm.scale(r2, torch.tensor([False, False]))  # returns [0.5 * 1 + 2, 0 + 2] = [2.5, 2]
    seen = torch.tensor([1.0, 3.0, 2.5, 2.0], dtype=torch.float64)
    # the count-weighted merge with the prior (mean 0, var 1, count 1e-4) is the variance of what was seen
    assert abs(float(norm.var) - float(seen.var(unbiased=False))) < 1e-3
    torch.testing.assert_close(out, (r2 / torch.sqrt(norm.var)).float())


def test_contract_errors_name_the_field():
    from dexforge.errors import ConfigError
    from dexforge.learn.vec_task import check_step_output

    task = PointReach(4)
    task.reset()
    obs, rew, dones, extras = task.step(torch.zeros(4, 2))
    check_step_output(task, (obs, rew, dones, extras))
    with pytest.raises(ConfigError, match="reward"):
        check_step_output(task, (obs, rew[:2], dones, extras))
    with pytest.raises(ConfigError, match="extras.time_outs"):
        check_step_output(task, (obs, rew, dones, {**extras, "time_outs": torch.zeros(4)}))
    with pytest.raises(ConfigError, match="ppo.n_steps"):
        _cfg(n_steps=0).validate()


def test_zero_init_actor_starts_at_the_prior():
    """A residual stage's untrained policy outputs exactly 0 (the prior alone); the default init does not."""
    from dexforge.learn.ppo import _build
    from dexforge.learn.rsl_glue import make_rsl_env

    env = make_rsl_env(PointReach(n=8), normalize_reward=False, gamma=0.95)
    obs = env.get_observations()
    torch.manual_seed(0)
    zero = _build(env, _cfg(zero_init_actor=True)).actor(obs)
    torch.manual_seed(0)
    default = _build(env, _cfg()).actor(obs)
    assert zero.shape == (8, 2) and torch.count_nonzero(zero) == 0
    assert default.abs().max() > 1e-3
