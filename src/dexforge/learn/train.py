"""Training one GenDexHand RL stage with the batched PPO (:func:`dexforge.learn.ppo.train`) and the inference
wrapper of a trained stage.

Stage directory layout::

    <stage_dir>/model.zip       PPO checkpoint (torch zip archive: actor, critic, optimizer, normalizers, step count)
    <stage_dir>/training.json   env steps done, per-iteration reward terms and success rate
    <stage_dir>/tb/             TensorBoard event files (reward/<term>, rollout/success_rate, loss/*, perf/*)
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from dexforge.errors import ConfigError
from dexforge.learn.ppo import PPOConfig, load_policy, train
from dexforge.learn.stage_env import StageEnv
from dexforge.learn.stage_task import StageTask

STAGE_CHECKPOINT = "model.zip"


@dataclass
class StageTrainResult:
    """Outcome of :func:`train_stage`."""

    timesteps: int
    """Env steps trained in total (including earlier runs continued with ``resume``)."""
    new_timesteps: int
    """Env steps trained by this call."""
    seconds: float
    """Wall time of this call (s)."""
    history: list[dict[str, float]]
    """Per PPO iteration: ``reward/<term>`` means, ``rollout/success_rate``, ``timesteps``."""
    best: dict[str, float] | None = None
    """``PPOConfig.keep_best``'s summary: the best iterate (env steps, windowed training success), the final
    success and ``use_best`` (the stage policy is that iterate; otherwise the last); None: no window with 8
    finished episodes."""


def train_stage(stage: StageEnv, stage_dir: str | Path, *, timesteps: int, cfg: PPOConfig | None = None,
                resume: bool = False, seed: int = 0, progress: bool = True,
                checkpoint_every: int = 0) -> StageTrainResult:
    """Train PPO on ``stage`` for ``timesteps`` env steps (more on ``resume``: continues model and count).

    With ``resume`` and an existing checkpoint, training continues from it until the total reaches
    ``timesteps``; a stage already at that count trains no further.
    """
    if timesteps < 0:
        raise ConfigError("must be >= 0", "timesteps")
    cfg = cfg or PPOConfig()
    if getattr(stage, "prior", None) is not None and not cfg.zero_init_actor:
        cfg = replace(cfg, zero_init_actor=True)  # the untrained residual policy is the prior itself
    cfg = replace(cfg, keep_best=True)  # the stage policy is the iterate with the best training success
    if checkpoint_every:
        cfg = replace(cfg, checkpoint_every=checkpoint_every)
    res = train(StageTask(stage), cfg, stage_dir, total_env_steps=timesteps, seed=seed, resume=resume,
                progress=progress, checkpoint_name=STAGE_CHECKPOINT)
    for h in res.history:
        h.setdefault("timesteps", h["env_steps"])
    return StageTrainResult(res.env_steps, res.new_env_steps, res.seconds, res.history, res.best)


def has_policy(stage_dir: str | Path) -> bool:
    """Whether ``stage_dir`` holds a trained stage policy."""
    return (Path(stage_dir) / STAGE_CHECKPOINT).is_file()


class StagePolicy:
    """A trained stage for inference: ``policy(obs [N, D]) -> actions [N, A]`` (deterministic by default)."""

    def __init__(self, stage_dir: str | Path, *, deterministic: bool = True):
        stage_dir = Path(stage_dir)
        if not has_policy(stage_dir):
            raise ConfigError(f"no trained model in {stage_dir} (run `dexforge train` first)", "stage_dir")
        self._policy = load_policy(stage_dir, deterministic=deterministic, checkpoint_name=STAGE_CHECKPOINT,
                                   best=True)
        self.deterministic = deterministic

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self._policy(np.asarray(obs, dtype=np.float32)).numpy().astype(np.float64)
