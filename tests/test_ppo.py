"""GenDexHand stages on the batched PPO (rsl-rl): a tiny run raises the return of a reach stage; resume continues."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("rsl_rl")


@pytest.fixture(scope="module", autouse=True)
def _one_thread():
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _reach_fns():
    """A hand-written reach stage (the contract of generated code): palm to the target pose."""
    from dexforge.learn.bench import approach_stage_functions

    return approach_stage_functions()


def _reach_stage(num_envs=16, steps=20, action_type="ee_delta"):
    from dexforge.learn.stage_env import StageEnv
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    cfg = SceneConfig(objects=[{"name": "apple", "asset": "everyday/apple", "pos": [0.15, 0.25, 0.0]}])
    sim = BatchSim.from_scene(cfg, num_envs, nthread=1)
    p0, q0 = sim.palm_pos[0], sim.palm_quat[0]
    tgt = (np.array([p0 + [0.0, 0.0, -0.06]]), np.array([q0]))
    sim.set_control_mode("arm", action_type=action_type)
    return StageEnv(sim, _reach_fns(), control_mode="arm", episode_steps=steps, targets=tgt,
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

    Normalization is off here as in the SB3-era test (docs/policy.md: reward normalization hurt this stage).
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
    import torch

    from dexforge.learn.train import train_stage

    stage = _reach_stage(num_envs=8, steps=10)
    first = train_stage(stage, tmp_path / "s", timesteps=320, cfg=_cfg(), progress=False)
    assert first.timesteps == 320
    again = train_stage(stage, tmp_path / "s", timesteps=800, cfg=_cfg(), progress=False, resume=True)
    assert again.new_timesteps == again.timesteps - 320 and again.timesteps >= 800
    meta = json.loads((tmp_path / "s" / "training.json").read_text())
    assert meta["env_steps"] == again.timesteps
    ckpt = torch.load(tmp_path / "s" / "model.zip", weights_only=False)
    assert ckpt["env_steps"] == again.timesteps
    # a finished stage trains no further
    idle = train_stage(stage, tmp_path / "s", timesteps=800, cfg=_cfg(), progress=False, resume=True)
    assert idle.new_timesteps == 0 and idle.timesteps == again.timesteps


def test_stage_task_matches_stage_env_numpy_path():
    """The tensor adapter gives the same rewards, dones and observations as StageEnv's numpy step."""
    import torch

    from dexforge.learn.stage_task import StageTask

    a_env, b_env = _reach_stage(num_envs=4, steps=5, action_type="delta"), _reach_stage(num_envs=4, steps=5,
                                                                                        action_type="delta")
    task = StageTask(b_env)
    a_env.reset_worlds(np.arange(4), np.zeros(4, dtype=np.int64))
    task.reset()
    rng = np.random.default_rng(0)
    for _ in range(7):  # crosses the 5-step limit: time-outs and auto-reset
        act = rng.uniform(-1, 1, (4, task.num_actions))
        obs_a, rew_a, term_a, trunc_a, *_ = a_env.step(act)
        obs_b, rew_b, dones_b, extras = task.step(torch.from_numpy(act).float())
        np.testing.assert_allclose(rew_b.numpy(), rew_a, rtol=1e-5, atol=1e-6)
        assert (dones_b.numpy() == (term_a | trunc_a)).all()
        assert (extras["time_outs"].numpy() == trunc_a).all()
        np.testing.assert_allclose(obs_b.numpy(), obs_a, rtol=1e-5, atol=1e-5)
