"""PPO on the batched sim: a tiny run raises the return of a trivial reach stage; --resume continues."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")


@pytest.fixture(scope="module", autouse=True)
def _one_thread():
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _reach_stage(num_envs=16, steps=20, action_type="ee_delta"):
    from dexforge.learn.ppo import StageEnv
    from dexforge.rewards import StageCode, StageFacts, extract_weights, load_stage_functions
    from dexforge.rewards.templates import render_obs, render_reward, render_success
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    cfg = SceneConfig(objects=[{"name": "apple", "asset": "everyday/apple", "pos": [0.15, 0.25, 0.0]}])
    sim = BatchSim.from_scene(cfg, num_envs, nthread=1)
    f = StageFacts(action="approach", object="apple", has_target=True, distance=0.02)
    code = StageCode(render_reward(f), render_success(f), render_obs(f))
    code.weights = extract_weights(code.reward)
    fns = load_stage_functions(code)
    p0, q0 = sim.palm_pos[0], sim.palm_quat[0]
    tgt = (np.array([p0 + [0.0, 0.0, -0.06]]), np.array([q0]))
    sim.set_control_mode("arm", action_type=action_type)
    return StageEnv(sim, fns, control_mode="arm", episode_steps=steps, targets=tgt,
                    start_states=sim.get_state()[:1])


def _mean_return(stage, policy) -> float:
    total = np.zeros(stage.num_envs)
    alive = np.ones(stage.num_envs, dtype=bool)
    stage.reset_worlds(np.arange(stage.num_envs), np.zeros(stage.num_envs, dtype=np.int64))
    obs = stage.observe()
    for _ in range(stage.episode_steps):
        obs, rew, term, trunc, *_ = stage.step(policy(obs), auto_reset=False)
        total += rew * alive
        alive &= ~(term | trunc)
    return float(total.mean())


def _cfg(**kw):
    from dexforge.learn.ppo import PPOConfig

    return PPOConfig(n_steps=20, batch_size=160, learning_rate=kw.pop("learning_rate", 1e-3), net_arch=[32, 32], **kw)


def test_tiny_ppo_raises_return_on_reach(tmp_path):
    """Joint-delta reach 6 cm down, target offset in the observation, dense reward + success bonus.

    Measured cause of the earlier failure: SB3 ``VecNormalize`` reward normalisation. With it the stochastic
    policy succeeds in ~70-90 % of episodes late in training but the deterministic policy returns 19.8 (holding
    still: 20.7); without normalisation the same budget gives ~37 (docs/policy.md).
    """
    from dexforge.learn.train import StagePolicy, train_stage

    stage = _reach_stage(action_type="delta")
    before = _mean_return(stage, lambda o: np.zeros((stage.num_envs, stage.action_dim)))  # = untrained mean action
    res = train_stage(stage, tmp_path / "reach", timesteps=12800, cfg=_cfg(learning_rate=3e-4, normalize=False),
                      progress=False)
    assert res.timesteps >= 6400
    assert any(k.startswith("reward/reach") for k in res.history[-1])
    after = _mean_return(stage, StagePolicy(tmp_path / "reach"))
    assert after > before + 3.0, (before, after)


def test_resume_continues_step_count(tmp_path):
    from stable_baselines3 import PPO

    from dexforge.learn.train import train_stage

    stage = _reach_stage(num_envs=8, steps=10)
    first = train_stage(stage, tmp_path / "s", timesteps=320, cfg=_cfg(), progress=False)
    assert first.timesteps == 320
    again = train_stage(stage, tmp_path / "s", timesteps=800, cfg=_cfg(), progress=False, resume=True)
    assert again.new_timesteps == again.timesteps - 320 and again.timesteps >= 800
    meta = json.loads((tmp_path / "s" / "training.json").read_text())
    assert meta["timesteps"] == again.timesteps
    assert PPO.load(tmp_path / "s" / "model.zip", device="cpu").num_timesteps == again.timesteps
    # a finished stage trains no further
    idle = train_stage(stage, tmp_path / "s", timesteps=800, cfg=_cfg(), progress=False, resume=True)
    assert idle.new_timesteps == 0 and idle.timesteps == again.timesteps
