"""Batched PPO for every recipe: rsl-rl-lib's ``PPO`` on a :class:`~dexforge.learn.vec_task.VecTask`.

``train(task, cfg, out_dir, total_env_steps=...)`` runs rollouts of ``cfg.n_steps`` steps on all N worlds
(torch tensors end to end: observations, rewards, dones, actions; GAE in rsl-rl's storage), then
``cfg.n_epochs`` epochs of minibatch updates. Observations are normalized by rsl-rl's empirical normalizer
inside the models, rewards by the running return scale (:class:`~dexforge.learn.rsl_glue.ReturnNormalizer`).

Run directory ``out_dir``::

    checkpoint.pt   actor, critic, optimizer, normalizers, env steps, iteration, RNG states (atomic)
    training.json   env steps, seconds, config, per-iteration history (reward terms, success rate)
    tb/             TensorBoard scalars: reward/<term>, reward/total, rollout/success_rate, loss/*, perf/*

``resume=True`` continues from ``checkpoint.pt`` until ``total_env_steps`` (an already-finished run trains no
further). The same seed on the same task gives the same weights. ``load_policy(out_dir)`` returns the
deterministic policy ``obs [N, O] -> actions [N, A]`` (clipped to [-1, 1]).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch

from dexforge.errors import ConfigError
from dexforge.learn.best_iterate import BestIterate
from dexforge.learn.cpu_speed import UpdateThreads, swap_tanh
from dexforge.learn.vec_task import VecTask
from dexforge.utils.io import atomic_write_json

CHECKPOINT = "checkpoint.pt"


@dataclass
class PPOConfig:
    """PPO hyperparameters; defaults from GenDexHand Table 2 where it gives them."""

    learning_rate: float = 3e-4
    """Adam step size (GenDexHand: 3e-4); the start value when ``schedule`` is ``adaptive``."""
    gamma: float = 0.998
    """Discount factor (GenDexHand: 0.998)."""
    gae_lambda: float = 0.95
    """GAE parameter (GenDexHand: 0.95)."""
    n_epochs: int = 4
    """Update epochs per rollout (GenDexHand: 4)."""
    clip_range: float = 0.2
    """Clipping coefficient of the surrogate and the value loss (GenDexHand: 0.2)."""
    ent_coef: float = 0.01
    """Entropy coefficient (GenDexHand: 0.01)."""
    vf_coef: float = 0.75
    """Value-function coefficient (GenDexHand: 0.75)."""
    n_steps: int = 16
    """Rollout length per world between updates (samples per update = n_steps * num_envs)."""
    batch_size: int = 1024
    """Minibatch size (rsl-rl gets ``num_mini_batches = n_steps * num_envs // batch_size``, at least 1). Not in
    GenDexHand's table; on this CPU an update costs about one minibatch pass per minibatch (N = 64: 1.22 s with
    256, 0.38 s with 1024 at load 14.7), so the default keeps the update under the rollout's cost."""
    net_arch: list[int] = field(default_factory=lambda: [128, 128])
    """Hidden layers of the policy and value MLPs (small: CPU)."""
    activation: str = "tanh"
    """Hidden activation (rsl-rl names: tanh, elu, relu...)."""
    log_std_init: float = -1.0
    """Initial log standard deviation of the Gaussian policy (exp(-1) ~ 0.37 of the action range)."""
    zero_init_actor: bool = False
    """Zero the actor's output layer, so the initial mean action is exactly 0. For a residual stage the untrained
    policy is then the primitive prior itself (residual policy learning); ``train_stage`` turns it on whenever
    the stage has a prior. Measured: with the default initialization, a drawer grasp whose prior alone succeeded
    in 63/64 worlds succeeded in 0/64 after 2,000 PPO steps (a random non-zero residual on every step)."""
    max_grad_norm: float = 0.5
    """Gradient clipping."""
    normalize: bool = True
    """Running observation normalization (rsl-rl ``EmpiricalNormalization``) and reward scaling by the running
    standard deviation of the discounted return."""
    schedule: str = "fixed"
    """Learning-rate schedule: ``fixed`` or rsl-rl's KL-``adaptive``."""
    desired_kl: float = 0.01
    """Target KL per update for the ``adaptive`` schedule."""
    checkpoint_every: int = 0
    """Write ``checkpoint.pt`` every this many env steps (0: only at the end)."""
    threads: int = 1
    """``torch.set_num_threads`` during the rollout (0: leave torch's setting). On the shared 2-core CPU 1 is
    best: the policy's forward pass is small and the sim threads need the cores."""
    keep_best: bool = False
    """Roll a collapsed run back (:mod:`dexforge.learn.best_iterate`): keep the iterate with the best training
    success over ``best_window`` iterations, and make it the run's policy when the final window's success has
    fallen ``rollback_drop`` or more below it. ``train_stage`` turns it on: on working priors the training
    success of a residual stage stayed at 0.8-1.0 for 20k steps and then fell to 0 within a few iterations
    (``docs/rl.md``)."""
    best_window: int = 5
    """Iterations in the ``keep_best`` success window."""
    rollback_drop: float = 0.2
    """``keep_best``: fall of the final window's success below the best one's that rolls the run back."""
    update_threads: int = 0
    """``torch`` threads of each update (the sim is idle then). 0: timed and chosen between 1 and the CPU count
    while training (:class:`~dexforge.learn.cpu_speed.UpdateThreads`; the weights do not depend on it)."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def validate(self) -> None:
        for name in ("n_steps", "batch_size", "n_epochs"):
            if getattr(self, name) < 1:
                raise ConfigError("must be >= 1", f"ppo.{name}")
        if self.update_threads < 0:
            raise ConfigError("must be >= 0 (0: chosen by timing)", "ppo.update_threads")
        if self.schedule not in ("fixed", "adaptive"):
            raise ConfigError("must be 'fixed' or 'adaptive'", "ppo.schedule")
        if not self.net_arch:
            raise ConfigError("needs at least one hidden layer", "ppo.net_arch")


@dataclass
class TrainResult:
    """Outcome of :func:`train`."""

    env_steps: int
    """Env steps trained in total (including earlier runs continued with ``resume``)."""
    new_env_steps: int
    """Env steps trained by this call."""
    seconds: float
    """Wall time of this call's training loop (s)."""
    history: list[dict[str, float]]
    """Per iteration: ``env_steps``, ``reward/<term>``, ``reward/total``, ``rollout/success_rate``, ``sps``."""
    best: dict[str, float] | None = None
    """``keep_best``: the best iterate's env steps and windowed training success, the final window's, and
    ``use_best`` (whether the run was rolled back to it); None: off or no window with enough episodes."""


def rsl_config(cfg: PPOConfig, num_envs: int) -> dict[str, Any]:
    """The rsl-rl train config (runner-style dict) for ``cfg`` at ``num_envs`` worlds."""
    model = {"hidden_dims": list(cfg.net_arch), "activation": cfg.activation, "obs_normalization": cfg.normalize}
    return {
        "num_steps_per_env": cfg.n_steps,
        "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
        "multi_gpu": None,
        "algorithm": {
            "class_name": "rsl_rl.algorithms:PPO", "num_learning_epochs": cfg.n_epochs,
            "num_mini_batches": max(1, (cfg.n_steps * num_envs) // cfg.batch_size), "clip_param": cfg.clip_range,
            "gamma": cfg.gamma, "lam": cfg.gae_lambda, "value_loss_coef": cfg.vf_coef, "entropy_coef": cfg.ent_coef,
            "learning_rate": cfg.learning_rate, "max_grad_norm": cfg.max_grad_norm, "schedule": cfg.schedule,
            "desired_kl": cfg.desired_kl,
        },
        "actor": {"class_name": "rsl_rl.models:MLPModel", **model, "distribution_cfg": {
            "class_name": "rsl_rl.modules:GaussianDistribution", "init_std": math.exp(cfg.log_std_init),
            "std_type": "log"}},
        "critic": {"class_name": "rsl_rl.models:MLPModel", **model},
    }


def _build(env, cfg: PPOConfig):
    from dexforge.errors import require

    require("rsl_rl", "rl")
    from rsl_rl.algorithms import PPO

    with contextlib.redirect_stdout(io.StringIO()):  # construct_algorithm prints the models
        alg = PPO.construct_algorithm(env.get_observations(), env, rsl_config(cfg, env.num_envs), "cpu")
    if cfg.zero_init_actor:
        zero_output_layer(alg.actor)
    swap_tanh(alg.actor)
    swap_tanh(alg.critic)
    return alg


def zero_output_layer(model: torch.nn.Module) -> None:
    """Zero the weights and bias of ``model``'s last linear layer (the action mean; the log-std is separate)."""
    last = [m for m in model.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.zero_()


class _Progress:
    """A tqdm bar on a terminal; otherwise one line per ~10 % on stderr."""

    def __init__(self, total: int, start: int, enabled: bool):
        self.total, self.enabled, self.bar, self.next_line = total, enabled, None, start
        if enabled and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=start, unit="step", desc="ppo")

    def update(self, done: int, stats: dict[str, float]) -> None:
        if not self.enabled:
            return
        sr = stats.get("rollout/success_rate")
        text = f"return {stats.get('reward/total', 0.0):.3f}" + (f" success {sr:.2f}" if sr is not None else "")
        if self.bar is not None:
            self.bar.n = done
            self.bar.set_postfix_str(text)
            return
        if done >= self.next_line or done >= self.total:
            print(f"ppo {done}/{self.total} env steps ({100 * done / max(self.total, 1):.0f} %) {text} "
                  f"{stats.get('sps', 0):.0f} steps/s", file=sys.stderr, flush=True)
            self.next_line = done + max(self.total // 10, 1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def train(task: VecTask, cfg: PPOConfig | None, out_dir: str | Path, *, total_env_steps: int, seed: int = 0,
          resume: bool = False, progress: bool = True, checkpoint_name: str = CHECKPOINT,
          on_iteration: Callable[[dict[str, float]], None] | None = None) -> TrainResult:
    """Train PPO on ``task`` until ``total_env_steps`` env steps (summed over worlds); see the module docstring.

    ``on_iteration``: called with each iteration's history row after the iteration (outside its timing; the
    throughput bench steps the simulator there, so that the two rates are measured side by side).

    ``checkpoint_name``: file name of the checkpoint in ``out_dir`` (GenDexHand stage directories keep
    ``model.zip``; ``torch.save`` writes a zip archive)."""
    from dexforge.learn.rsl_glue import make_rsl_env

    cfg = cfg or PPOConfig()
    cfg.validate()
    if total_env_steps < 0:
        raise ConfigError("must be >= 0", "total_env_steps")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    old_threads = torch.get_num_threads()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    roll_threads, upd_threads = torch.get_num_threads(), UpdateThreads(cfg.update_threads)
    try:
        torch.manual_seed(seed)
        env = make_rsl_env(task, normalize_reward=cfg.normalize, gamma=cfg.gamma)
        alg = _build(env, cfg)
        done, it, history, seconds_before = 0, 0, [], 0.0
        ckpt = out / checkpoint_name
        if resume and ckpt.is_file():
            state = torch.load(ckpt, weights_only=False, map_location="cpu")
            alg.load(state["alg"], None, strict=True)
            if env.reward_norm is not None and state.get("reward_norm"):
                env.reward_norm.load_state_dict(state["reward_norm"])
            torch.set_rng_state(state["torch_rng"])
            done, it = int(state["env_steps"]), int(state["iteration"])
            if (out / "training.json").is_file():
                prev = json.loads((out / "training.json").read_text())
                history, seconds_before = list(prev.get("history", [])), float(prev.get("seconds", 0.0))
        start = done
        best_path = out / f"best_{checkpoint_name}"
        if start == 0:
            best_path.unlink(missing_ok=True)  # a fresh run: no stale best iterate from an earlier one
        best = BestIterate(cfg.keep_best, cfg.best_window, cfg.rollback_drop, best_path, history,
                           start_env_steps=task.num_envs * task.max_episode_length)
        meta = {"num_obs": task.num_obs, "num_actions": task.num_actions, "ppo": cfg.to_dict()}
        per_iter = cfg.n_steps * task.num_envs
        writer = _writer(out / "tb")
        bar = _Progress(total_env_steps, done, progress)
        last_ckpt = done
        t0 = time.perf_counter()
        obs = env.get_observations()
        alg.train_mode()
        while done < total_env_steps:
            t_it = time.perf_counter()
            with torch.inference_mode():
                for _ in range(cfg.n_steps):
                    actions = alg.act(obs)
                    obs, rew, dones, extras = env.step(actions)
                    alg.process_env_step(obs, rew, dones, extras)
                alg.compute_returns(obs)
            t_roll = time.perf_counter() - t_it
            n_upd = upd_threads.choose()
            torch.set_num_threads(n_upd)
            losses, stats = alg.update()
            torch.set_num_threads(roll_threads)
            upd_threads.record(n_upd, time.perf_counter() - t_it - t_roll)
            done += per_iter
            it += 1
            dt = time.perf_counter() - t_it
            row = {"env_steps": float(done), **env.pop_stats(), "sps": per_iter / dt, "rollout_seconds": t_roll,
                   "update_seconds": dt - t_roll, "update_threads": float(n_upd)}
            history.append(row)
            if writer is not None:
                for k, v in row.items():
                    if k != "env_steps":
                        writer.add_scalar(k if "/" in k else f"perf/{k}", v, done)
                for k, v in losses.items():
                    writer.add_scalar(f"loss/{k}", v, done)
                for k, v in stats.items():
                    writer.add_scalar(k, v, done)
            bar.update(done, row)
            best.update(row, lambda path, d=done, i=it: _save(path, alg, env, d, i, meta))
            if on_iteration is not None:
                on_iteration(row)
            if cfg.checkpoint_every and done - last_ckpt >= cfg.checkpoint_every and done < total_env_steps:
                _save(out / checkpoint_name, alg, env, done, it, meta)
                _write_summary(out, task, cfg, seed, done, seconds_before + time.perf_counter() - t0, history,
                               best.summary())
                last_ckpt = done
        seconds = time.perf_counter() - t0
        bar.close()
        if writer is not None:
            writer.close()
        _save(out / checkpoint_name, alg, env, done, it, meta)
        chosen = best.summary()
        _write_summary(out, task, cfg, seed, done, seconds_before + seconds, history, chosen)
        return TrainResult(done, done - start, seconds, history, chosen)
    finally:
        torch.set_num_threads(old_threads)


def _write_summary(out: Path, task: VecTask, cfg: PPOConfig, seed: int, done: int, seconds: float,
                   history: list[dict[str, float]], best: dict[str, float] | None = None) -> None:
    """``training.json`` (atomic), written with every checkpoint so a killed run resumes with its history."""
    atomic_write_json(out / "training.json", {
        "env_steps": done, "seconds": seconds, "ppo": cfg.to_dict(), "seed": seed, "num_envs": task.num_envs,
        "num_obs": task.num_obs, "num_actions": task.num_actions, "max_episode_length": task.max_episode_length,
        "best": best, "history": history})


def _writer(path: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # pragma: no cover - tensorboard ships with the rl extra
        return None
    return SummaryWriter(str(path))


def _save(path: Path, alg, env, done: int, it: int, meta: dict) -> None:
    """Atomic checkpoint write (a temporary file, then a rename)."""
    state = {"alg": alg.save(), "env_steps": done, "iteration": it, "torch_rng": torch.get_rng_state(),
             "reward_norm": env.reward_norm.state_dict() if env.reward_norm is not None else None,
             "meta": meta}
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    tmp.replace(path)


def load_policy(out_dir: str | Path, *, deterministic: bool = True, checkpoint_name: str = CHECKPOINT,
                best: bool = False) -> Callable[[torch.Tensor], torch.Tensor]:
    """The trained policy of ``out_dir``: ``obs [N, O]`` (tensor or array) -> actions [N, A] in [-1, 1].

    ``best``: the ``keep_best`` iterate where the run was rolled back to it (``training.json`` ``best.use_best``),
    else the last."""
    if best and (Path(out_dir) / f"best_{checkpoint_name}").is_file():
        meta = Path(out_dir) / "training.json"
        info = json.loads(meta.read_text()).get("best") if meta.is_file() else None
        if info and info.get("use_best"):
            checkpoint_name = f"best_{checkpoint_name}"
    from tensordict import TensorDict

    from dexforge.errors import require

    require("rsl_rl", "rl")
    from rsl_rl.models import MLPModel

    path = Path(out_dir) / checkpoint_name
    if not path.is_file():
        raise ConfigError(f"no trained policy in {out_dir} (no {checkpoint_name}; train first)", "out_dir")
    state = torch.load(path, weights_only=False, map_location="cpu")
    meta = state["meta"]
    cfg = PPOConfig(**meta["ppo"]) if "ppo" in meta else PPOConfig()
    num_obs, num_actions = int(meta["num_obs"]), int(meta["num_actions"])
    dummy = TensorDict({"policy": torch.zeros(1, num_obs)}, batch_size=[1])
    actor_cfg = dict(rsl_config(cfg, 1)["actor"])
    actor_cfg.pop("class_name")
    actor = MLPModel(dummy, {"actor": ["policy"]}, "actor", num_actions, **actor_cfg)
    actor.load_state_dict(state["alg"]["actor_state_dict"])
    swap_tanh(actor)
    actor.eval()

    def policy(obs) -> torch.Tensor:
        o = torch.as_tensor(obs, dtype=torch.float32)
        with torch.inference_mode():
            td = TensorDict({"policy": o}, batch_size=[o.shape[0]])
            a = actor(td, stochastic_output=not deterministic)
        return a.clamp(-1.0, 1.0)

    policy.num_obs, policy.num_actions = num_obs, num_actions  # type: ignore[attr-defined]
    return policy
