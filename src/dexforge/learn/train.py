"""Training one RL stage with PPO: checkpoints, ``--resume`` (continues the step count), TensorBoard, and
the inference wrapper of a trained stage.

Stage directory layout::

    <stage_dir>/model.zip          SB3 PPO weights (latest checkpoint)
    <stage_dir>/vecnormalize.pkl   observation/reward normalisation statistics
    <stage_dir>/training.json      timesteps done, per-rollout reward terms and success rate
    <stage_dir>/tb/                TensorBoard event files (reward/<term>, rollout/success_rate, train/*)
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dexforge.errors import ConfigError
from dexforge.learn.ppo import PPOConfig, StageEnv, build_model, make_callback, make_vec_env
from dexforge.utils.io import atomic_write_json


@dataclass
class StageTrainResult:
    """Outcome of :func:`train_stage`."""

    timesteps: int
    """Env steps trained in total (including earlier runs continued with ``resume``)."""
    new_timesteps: int
    """Env steps trained by this call."""
    seconds: float
    history: list[dict[str, float]]
    """Per rollout: ``reward/<term>`` means, ``rollout/success_rate``, ``timesteps``."""


def _save(model, vec, stage_dir: Path) -> None:
    tmp = stage_dir / "model.tmp.zip"
    model.save(tmp)
    tmp.replace(stage_dir / "model.zip")
    if vec is not None:
        tmpn = stage_dir / "vecnormalize.tmp.pkl"
        vec.save(str(tmpn))
        tmpn.replace(stage_dir / "vecnormalize.pkl")


def train_stage(stage: StageEnv, stage_dir: str | Path, *, timesteps: int, cfg: PPOConfig | None = None,
                resume: bool = False, seed: int = 0, progress: bool = True,
                checkpoint_every: int = 0) -> StageTrainResult:
    """Train PPO on ``stage`` for ``timesteps`` env steps (more on ``resume``: continues model and count).

    With ``resume`` and an existing ``model.zip``, training continues from it until the total reaches
    ``timesteps``; a stage already at that count trains no further.
    """
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    cfg = cfg or PPOConfig()
    if timesteps < 0:
        raise ConfigError("must be >= 0", "timesteps")
    stage_dir = Path(stage_dir)
    stage_dir.mkdir(parents=True, exist_ok=True)
    vec = make_vec_env(stage)
    prev: dict[str, Any] = {}
    have = resume and (stage_dir / "model.zip").is_file()
    if have:
        if cfg.normalize and (stage_dir / "vecnormalize.pkl").is_file():
            vec = VecNormalize.load(str(stage_dir / "vecnormalize.pkl"), vec)
            vec.training = True
        model = PPO.load(stage_dir / "model.zip", env=vec, device="cpu")
        model.tensorboard_log = str(stage_dir / "tb")
        if (stage_dir / "training.json").is_file():
            prev = json.loads((stage_dir / "training.json").read_text())
    else:
        if cfg.normalize:
            vec = VecNormalize(vec, norm_obs=True, norm_reward=True, gamma=cfg.gamma, clip_obs=10.0)
        model = build_model(vec, cfg, seed=seed, tensorboard_log=str(stage_dir / "tb"))
    done_before = int(model.num_timesteps) if have else 0
    remaining = max(0, int(timesteps) - done_before)
    norm = vec if isinstance(vec, VecNormalize) else None
    cb = make_callback(stage, checkpoint_every=checkpoint_every, save_fn=lambda m: _save(m, norm, stage_dir))
    t0 = time.perf_counter()
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=cb, reset_num_timesteps=not have, progress_bar=progress,
                    tb_log_name="ppo")
    seconds = time.perf_counter() - t0
    _save(model, norm, stage_dir)
    history = list(prev.get("history", [])) + cb.history
    total = int(model.num_timesteps)
    atomic_write_json(stage_dir / "training.json", {
        "timesteps": total, "seconds": float(prev.get("seconds", 0.0)) + seconds, "ppo": cfg.to_dict(),
        "num_envs": stage.num_envs, "episode_steps": stage.episode_steps, "control_mode": stage.control_mode,
        "history": history,
    })
    return StageTrainResult(total, total - done_before, seconds, history)


class StagePolicy:
    """A trained stage for inference: ``policy(obs [N, D]) -> actions [N, A]`` (deterministic by default)."""

    def __init__(self, stage_dir: str | Path, *, deterministic: bool = True):
        import pickle

        from stable_baselines3 import PPO

        stage_dir = Path(stage_dir)
        if not (stage_dir / "model.zip").is_file():
            raise ConfigError(f"no trained model in {stage_dir} (run `dexforge train` first)", "stage_dir")
        self.model = PPO.load(stage_dir / "model.zip", device="cpu")
        self.obs_rms = None
        self.clip_obs = 10.0
        p = stage_dir / "vecnormalize.pkl"
        if p.is_file():
            with open(p, "rb") as f:
                norm = pickle.load(f)  # noqa: S301 - our own file
            self.obs_rms, self.clip_obs, self.epsilon = norm.obs_rms, norm.clip_obs, norm.epsilon
        self.deterministic = deterministic

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float32)
        if self.obs_rms is not None:
            o = np.clip((o - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon), -self.clip_obs,
                        self.clip_obs).astype(np.float32)
        a, _ = self.model.predict(o, deterministic=self.deterministic)
        return np.asarray(a)
