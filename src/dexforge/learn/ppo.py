"""PPO on the batched sim: a stage environment over :class:`~dexforge.sim.BatchSim`, its stable-baselines3
``VecEnv`` adapter (one SB3 env per world), GenDexHand's hyperparameters and the logging callback.

The stage environment (:class:`StageEnv`) owns the stage's control mode, its generated functions, the pool of
start states (the previous stage's successful end states) and per-world episode bookkeeping. Worlds that end
(success, failure or the step limit) restart from a start state drawn from the pool.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from dexforge.errors import ConfigError
from dexforge.rewards.codegen import StageFunctions
from dexforge.rewards.env_view import EnvView, StateSnapshot


@dataclass
class PPOConfig:
    """PPO hyperparameters; defaults from GenDexHand Table 2 where it gives them."""

    learning_rate: float = 3e-4
    """Adam step size (GenDexHand: 3e-4)."""
    gamma: float = 0.998
    """Discount factor (GenDexHand: 0.998)."""
    gae_lambda: float = 0.95
    """GAE parameter (GenDexHand: 0.95)."""
    n_epochs: int = 4
    """Update epochs per rollout (GenDexHand: 4)."""
    clip_range: float = 0.2
    """Clipping coefficient (GenDexHand: 0.2)."""
    ent_coef: float = 0.01
    """Entropy coefficient (GenDexHand: 0.01)."""
    vf_coef: float = 0.75
    """Value-function coefficient (GenDexHand: 0.75)."""
    n_steps: int = 16
    """Rollout length per world between updates (samples per update = n_steps * num_envs)."""
    batch_size: int = 256
    """Minibatch size."""
    net_arch: list[int] = field(default_factory=lambda: [128, 128])
    """Hidden layers of the policy and value MLPs (small: CPU)."""
    log_std_init: float = -1.0
    """Initial log standard deviation of the Gaussian policy (exp(-1) ~ 0.37 of the action range)."""
    max_grad_norm: float = 0.5
    """Gradient clipping."""
    normalize: bool = True
    """Running observation and reward normalisation (SB3 ``VecNormalize``)."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def refreeze(sim, ids: np.ndarray) -> None:
    """Hold the frozen joints of worlds ``ids`` at their current (restored) values (``BatchSim.refreeze``)."""
    sim.refreeze(np.asarray(ids, dtype=np.int64))


class StageEnv:
    """One stage on all N worlds of a sim: start pool, control mode, reward/success/obs, auto-reset.

    ``start_states``: [M, S] rows of ``sim.get_state()`` to start episodes from (None: the scene's reset).
    ``targets``: optional (pos [M, 3], quat [M, 4]) target palm pose per start state.
    """

    def __init__(self, sim, fns: StageFunctions, *, control_mode: str, episode_steps: int = 200,
                 start_states: np.ndarray | None = None, targets: tuple[np.ndarray, np.ndarray] | None = None,
                 seed: int = 0, success_bonus: float | None = None, prior=None,
                 residual_scale: tuple[float, float] = (0.02, 0.15)):
        if episode_steps < 1:
            raise ConfigError("must be >= 1", "episode_steps")
        self.sim = sim
        self.fns = fns
        self.num_envs = sim.num_envs
        self.episode_steps = int(episode_steps)
        self.control_mode = control_mode
        self.start_states = None if start_states is None else np.asarray(start_states, dtype=np.float64)
        if self.start_states is not None and len(self.start_states) == 0:
            raise ConfigError("the start-state pool is empty (the previous stage had no successful episode)",
                              "start_states")
        self.targets = targets
        self.success_bonus = float(sum(w for w in fns.weights.values() if w > 0)) if success_bonus is None else success_bonus
        """Reward per remaining step paid on success (default: the largest per-step reward, sum of positive
        weights), so that terminating in success is never worse than lingering."""
        self.rng = np.random.default_rng(seed)
        self.prior = prior
        """Optional :class:`~dexforge.control.primitives.Primitive`: the action becomes a bounded residual on
        its joint targets (zero action = the primitive alone); needs the ``delta`` action type."""
        self.residual_scale = residual_scale
        """Residual at action 1 (rad or m) for (arm joints, other joints)."""
        self.view = EnvView(sim)
        self.start_index = np.zeros(self.num_envs, dtype=np.int64)  # [N] pool row of each world's episode
        self.steps = np.zeros(self.num_envs, dtype=np.int64)  # [N] steps in the current episode
        self.ep_return = np.zeros(self.num_envs)  # [N]
        self.term_sums: dict[str, float] = {}
        self.term_count = 0
        self.finished: list[dict[str, Any]] = []
        """Episodes finished since the last :meth:`pop_finished`: ``success``, ``fail``, ``length``, ``return``."""
        sim.set_control_mode(control_mode)
        if prior is not None and sim.control.action_type != "delta":
            raise ConfigError("a primitive prior needs joint residual actions (action_type 'delta')", "prior")
        self.action_dim = sim.action_dim
        self.reset_worlds(np.arange(self.num_envs))
        self.obs_dim = self.observe().shape[1]

    # ------------------------------------------------------------------------------------------ core
    def reset_worlds(self, ids: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Restart worlds ``ids`` from pool rows ``rows`` (random when None)."""
        ids = np.asarray(ids, dtype=np.int64)
        if len(ids) == 0:
            return
        sim = self.sim
        sim.reset(ids)
        if self.start_states is not None:
            if rows is None:
                rows = self.rng.integers(0, len(self.start_states), size=len(ids))
            sim.set_state(self.start_states[rows], ids)
            refreeze(sim, ids)
            sim.episode_step[ids] = 0
            self.start_index[ids] = rows
        if self.targets is not None:
            r = self.start_index[ids] if self.start_states is not None else np.zeros(len(ids), dtype=np.int64)
            self.view.set_target(self.targets[0][r], self.targets[1][r], ids)
        if self.prior is not None:
            self.prior.reset(ids)
        self.view.refresh()
        self.view.mark_start(ids, StateSnapshot.capture(sim))
        self.steps[ids] = 0
        self.ep_return[ids] = 0.0

    def observe(self) -> np.ndarray:
        """Flat float32 observations [N, D]: the sim's base observation + the stage's ``obs_extra``."""
        from dexforge.sim.gym_env import observe

        self.view.refresh()
        return observe(self.sim, lambda _sim: {k: _np(v) for k, v in self.fns.obs(self.view).items()})

    def reward(self, action: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Weighted total [N] (config weights over the code's terms, else the code's total) and the terms."""
        import torch

        total, terms = self.fns.reward(self.view, torch.from_numpy(np.asarray(action, dtype=np.float64)))
        terms_np = {k: _np(v).astype(np.float64).reshape(self.num_envs) for k, v in terms.items()}
        if self.fns.weights:
            tot = sum(self.fns.weights.get(k, 0.0) * v for k, v in terms_np.items())
            total_np = np.asarray(tot, dtype=np.float64).reshape(self.num_envs)
        else:
            total_np = _np(total).astype(np.float64).reshape(self.num_envs)
        return total_np, terms_np

    def evaluate(self) -> tuple[np.ndarray, np.ndarray]:
        out = self.fns.success(self.view)
        s = _np(out["success"]).astype(bool).reshape(self.num_envs)
        f = _np(out["fail"]).astype(bool).reshape(self.num_envs)
        return s & ~f, f

    def step(self, action: np.ndarray, *, auto_reset: bool = True):
        """Step every world. Returns obs [N, D] (reset ones for finished worlds when ``auto_reset``), reward [N],
        terminated [N], truncated [N], success [N], terminal obs [N, D] and terminal states [N, S]."""
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(self.num_envs, self.action_dim), -1, 1)
        if self.prior is not None:
            self._residual_step(a)
        else:
            safe_step(self.sim, a)
        self.view.refresh()
        rew, terms = self.reward(a)
        success, fail = self.evaluate()
        for k, v in terms.items():
            self.term_sums[k] = self.term_sums.get(k, 0.0) + float(v.mean())
        self.term_count += 1
        self.steps += 1
        self.ep_return += rew
        terminated = success | fail
        if self.success_bonus and success.any():
            # ending an episode in success must beat collecting per-step reward until the limit
            rew = rew + success * self.success_bonus * (self.episode_steps - self.steps + 1)
        truncated = (self.steps >= self.episode_steps) & ~terminated
        done = terminated | truncated
        obs = self.observe()
        term_obs = obs.copy()
        term_states = self.sim.get_state()
        ids = np.flatnonzero(done)
        for w in ids:
            self.finished.append({"success": bool(success[w]), "fail": bool(fail[w]), "length": int(self.steps[w]),
                                  "return": float(self.ep_return[w])})
        if auto_reset and len(ids):
            self.reset_worlds(ids)
            obs = self.observe()
        return obs, rew, terminated, truncated, success, term_obs, term_states

    def _residual_step(self, a: np.ndarray) -> None:
        """Joint targets = the prior's targets + ``residual_scale`` * action on the free joints (not cumulative)."""
        sim = self.sim
        free = sim.free_joint_ids
        arm = np.isin(free, np.asarray(sim.layout.groups.get("arm", []), dtype=np.int64))
        scale = np.where(arm, self.residual_scale[0], self.residual_scale[1])  # [A]
        t = self.prior.targets()  # [N, J]
        t[:, free] += a * scale
        sim.set_joint_targets(t)
        sim.step()

    def pop_stats(self) -> dict[str, float]:
        """Mean reward terms per step and success rate of finished episodes since the last call."""
        out = {f"reward/{k}": v / max(self.term_count, 1) for k, v in self.term_sums.items()}
        if self.finished:
            out["rollout/success_rate"] = float(np.mean([e["success"] for e in self.finished]))
            out["rollout/fail_rate"] = float(np.mean([e["fail"] for e in self.finished]))
            out["rollout/episodes"] = float(len(self.finished))
        self.term_sums, self.term_count, self.finished = {}, 0, []
        return out


def safe_step(sim, action: np.ndarray) -> bool:
    """``sim.step(action)``; when palm-space IK finds no solution, hold the targets for this step instead.

    Returns False when the action had to be dropped.
    """
    try:
        sim.step(action)
        return True
    except Exception as exc:  # noqa: BLE001 - mink raises its own NoSolutionFound
        if type(exc).__name__ != "NoSolutionFound":
            raise
        sim.step()
        return False


def _np(x) -> np.ndarray:
    if hasattr(x, "detach"):
        return x.detach().cpu().numpy()
    return np.asarray(x)


# ------------------------------------------------------------------------------------------- SB3 adapter


def make_vec_env(stage: StageEnv):
    """A stable-baselines3 ``VecEnv`` with one env per world of ``stage`` (imports SB3 lazily)."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecEnv

    class BatchSimVecEnv(VecEnv):
        """SB3 view of a :class:`StageEnv`: N envs stepped together in C threads."""

        def __init__(self, st: StageEnv):
            self.stage = st
            obs_space = gym.spaces.Box(-np.inf, np.inf, (st.obs_dim,), np.float32)
            act_space = gym.spaces.Box(-1.0, 1.0, (st.action_dim,), np.float32)
            super().__init__(st.num_envs, obs_space, act_space)
            self._actions = np.zeros((st.num_envs, st.action_dim))

        def reset(self):
            self.stage.reset_worlds(np.arange(self.num_envs))
            self.reset_infos = [{} for _ in range(self.num_envs)]
            return self.stage.observe()

        def step_async(self, actions):
            self._actions = np.asarray(actions)

        def step_wait(self):
            obs, rew, term, trunc, success, term_obs, _ = self.stage.step(self._actions)
            dones = term | trunc
            infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
            for w in np.flatnonzero(dones):
                infos[w] = {"terminal_observation": term_obs[w], "TimeLimit.truncated": bool(trunc[w]),
                            "is_success": bool(success[w])}
            return obs, rew.astype(np.float32), dones, infos

        def close(self):
            pass

        def get_attr(self, attr_name, indices=None):
            return [getattr(self.stage, attr_name, None)] * len(self._idx(indices))

        def set_attr(self, attr_name, value, indices=None):
            setattr(self.stage, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [None] * len(self._idx(indices))

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._idx(indices))

        def seed(self, seed=None):
            if seed is not None:
                self.stage.rng = np.random.default_rng(seed)
            return [seed] * self.num_envs

        def _idx(self, indices):
            if indices is None:
                return range(self.num_envs)
            return [indices] if isinstance(indices, int) else list(indices)

    return BatchSimVecEnv(stage)


def make_callback(stage: StageEnv, *, checkpoint_dir=None, checkpoint_every: int = 0, save_fn=None):
    """SB3 callback: TensorBoard scalars for every reward term + success rate per rollout; checkpoints."""
    from stable_baselines3.common.callbacks import BaseCallback

    class StageLogger(BaseCallback):
        def __init__(self):
            super().__init__()
            self.history: list[dict[str, float]] = []
            self._last_ckpt = 0

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            stats = stage.pop_stats()
            for k, v in stats.items():
                self.logger.record(k, v)
            stats["timesteps"] = float(self.num_timesteps)
            self.history.append(stats)
            if save_fn is not None and checkpoint_every and self.num_timesteps - self._last_ckpt >= checkpoint_every:
                save_fn(self.model)
                self._last_ckpt = self.num_timesteps

    return StageLogger()


def build_model(vec_env, cfg: PPOConfig, *, seed: int = 0, tensorboard_log: str | None = None):
    """SB3 PPO with ``cfg`` (MLP policy, tanh activations)."""
    import torch
    from stable_baselines3 import PPO

    n = vec_env.num_envs
    batch = min(cfg.batch_size, cfg.n_steps * n)
    return PPO(
        "MlpPolicy", vec_env, learning_rate=cfg.learning_rate, n_steps=cfg.n_steps, batch_size=batch,
        n_epochs=cfg.n_epochs, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_range,
        ent_coef=cfg.ent_coef, vf_coef=cfg.vf_coef, max_grad_norm=cfg.max_grad_norm, seed=seed, device="cpu",
        tensorboard_log=tensorboard_log, verbose=0,
        policy_kwargs={"net_arch": list(cfg.net_arch), "log_std_init": cfg.log_std_init, "activation_fn": torch.nn.Tanh},
    )
