"""Trajectory collection and Minari export.

* :class:`EpisodeRecorder` keeps per-world buffers for N parallel worlds and returns finished episodes;
* :func:`collect` rolls a policy out on a :class:`RolloutSource` until ``n_success`` successful episodes
  exist, counting every env step it took (successful and failed episodes, and unfinished ones);
* :class:`BatchSimSource` adapts a :class:`~dexforge.sim.BatchSim` (reward / evaluate / obs_extra callables,
  states from ``BatchSim.get_state``, i.e. ``mjSTATE_INTEGRATION``); :func:`mj_full_state` gives the
  ``mjSTATE_FULLPHYSICS`` vector of a plain ``MjData``;
* :func:`export_minari` writes a Minari dataset (``minari.create_dataset_from_buffers`` with
  ``EpisodeBuffer``; no jax needed) atomically, loadable with ``minari.load_dataset(dataset_id)``.

Episode layout (Minari's): ``observations`` [T+1, D] (the reset observation first), ``actions`` [T, A],
``rewards`` / ``terminations`` / ``truncations`` [T], ``infos`` a dict of [T+1, ...] arrays with at least
``state`` (simulator state after reset and after each step) and ``success``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import mujoco
import numpy as np

from dexforge.errors import ConfigError, DexforgeError, require

Policy = Callable[[np.ndarray], np.ndarray]
"""``policy(obs [N, D]) -> actions [N, A]``."""


class DatasetError(DexforgeError):
    """A dataset cannot be written or read (existing id, empty episode list, inconsistent shapes)."""


# ----------------------------------------------------------------------------------------------- records


@dataclass
class EpisodeRecord:
    """One finished episode of one world."""

    observations: np.ndarray  # [T+1, D]
    actions: np.ndarray  # [T, A]
    rewards: np.ndarray  # [T]
    terminations: np.ndarray  # [T] bool
    truncations: np.ndarray  # [T] bool
    infos: dict[str, np.ndarray]
    """Per-step info arrays [T+1, ...]; always ``state`` and ``success``."""
    env_id: int
    seed: int | None = None

    @property
    def length(self) -> int:
        return len(self.actions)

    @property
    def success(self) -> bool:
        return bool(self.infos["success"][-1])


@dataclass
class _Buffer:
    obs: list = field(default_factory=list)
    actions: list = field(default_factory=list)
    rewards: list = field(default_factory=list)
    terms: list = field(default_factory=list)
    truncs: list = field(default_factory=list)
    infos: dict[str, list] = field(default_factory=dict)
    seed: int | None = None


class EpisodeRecorder:
    """Per-world episode buffers for ``num_envs`` parallel worlds.

    Call :meth:`begin` with the reset observation/state of worlds that (re)start, then :meth:`step` once per
    control step with the post-step data of every world (before any reset). :meth:`step` closes the
    episodes of worlds whose ``terminated | truncated`` is set and returns them; with ``keep="success"``
    (default) only episodes whose last ``success`` is true are returned and kept in :attr:`episodes`.
    Counters: :attr:`env_steps` (all recorded world-steps), :attr:`n_success`, :attr:`n_failed`.
    """

    def __init__(self, num_envs: int, *, keep: str = "success"):
        if keep not in ("success", "all"):
            raise ConfigError("must be 'success' or 'all'", "keep")
        self.num_envs = int(num_envs)
        self.keep = keep
        self._buf: list[_Buffer | None] = [None] * self.num_envs
        self.episodes: list[EpisodeRecord] = []
        self.env_steps = 0
        self.success_steps = 0
        self.n_success = 0
        self.n_failed = 0

    def begin(self, env_ids, observations, states, infos: dict[str, Any] | None = None, seeds=None) -> None:
        """Start episodes in worlds ``env_ids`` [n] from reset observations [n, D] and states [n, S]."""
        ids = np.asarray(env_ids, dtype=np.int64).reshape(-1)
        obs = np.asarray(observations)
        st = np.asarray(states, dtype=np.float64)
        if len(obs) != len(ids) or len(st) != len(ids):
            raise ValueError(f"begin: {len(ids)} worlds but {len(obs)} observations and {len(st)} states")
        for k, w in enumerate(ids):
            b = _Buffer(seed=None if seeds is None else int(np.asarray(seeds).reshape(-1)[k]))
            b.obs.append(obs[k].copy())
            b.infos["state"] = [st[k].copy()]
            b.infos["success"] = [False]
            for key, v in (infos or {}).items():
                b.infos[key] = [np.asarray(v)[k].copy()]
            self._buf[w] = b

    def step(self, actions, observations, rewards, terminated, truncated, states, success,
             infos: dict[str, Any] | None = None) -> list[EpisodeRecord]:
        """Append one step for every world; returns the episodes that ended and are kept.

        Arrays are [N, ...]; ``observations``/``states`` are the post-step values (before any reset).
        """
        n = self.num_envs
        term = np.asarray(terminated, dtype=bool).reshape(n)
        trunc = np.asarray(truncated, dtype=bool).reshape(n)
        succ = np.asarray(success, dtype=bool).reshape(n)
        rew = np.asarray(rewards, dtype=np.float64).reshape(n)
        st = np.asarray(states, dtype=np.float64)
        finished: list[EpisodeRecord] = []
        for w in range(n):
            b = self._buf[w]
            if b is None:
                raise RuntimeError(f"world {w} stepped without begin(); call begin() after every reset")
            b.obs.append(np.asarray(observations[w]).copy())
            b.actions.append(np.asarray(actions[w]).copy())
            b.rewards.append(float(rew[w]))
            b.terms.append(bool(term[w]))
            b.truncs.append(bool(trunc[w]))
            b.infos["state"].append(st[w].copy())
            b.infos["success"].append(bool(succ[w]))
            for key, v in (infos or {}).items():
                if key in b.infos:
                    b.infos[key].append(np.asarray(v)[w].copy())
            self.env_steps += 1
            if term[w] or trunc[w]:
                ep = EpisodeRecord(
                    observations=np.stack(b.obs),
                    actions=np.stack(b.actions),
                    rewards=np.asarray(b.rewards),
                    terminations=np.asarray(b.terms),
                    truncations=np.asarray(b.truncs),
                    infos={k: np.stack([np.asarray(x) for x in v]) for k, v in b.infos.items()},
                    env_id=w,
                    seed=b.seed,
                )
                self._buf[w] = None
                if ep.success:
                    self.n_success += 1
                    self.success_steps += ep.length
                else:
                    self.n_failed += 1
                if ep.success or self.keep == "all":
                    self.episodes.append(ep)
                    finished.append(ep)
        return finished


# ------------------------------------------------------------------------------------------ rollout source


@dataclass
class StepOutput:
    """What a :class:`RolloutSource` returns per step (all [N, ...], post-step, before any reset)."""

    observations: np.ndarray  # [N, D]
    rewards: np.ndarray  # [N]
    terminated: np.ndarray  # [N] bool
    truncated: np.ndarray  # [N] bool
    success: np.ndarray  # [N] bool
    states: np.ndarray  # [N, S]
    infos: dict[str, np.ndarray] = field(default_factory=dict)


class RolloutSource(Protocol):
    """N worlds that do not auto-reset, so the final state of an episode can be recorded."""

    num_envs: int
    observation_space: Any
    """Single-world gymnasium space of observations."""
    action_space: Any
    """Single-world gymnasium space of actions."""

    def reset(self, env_ids: np.ndarray, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Reset worlds ``env_ids``; returns their observations [n, D] and states [n, S]."""
        ...

    def step(self, actions: np.ndarray) -> StepOutput: ...


class BatchSimSource:
    """A :class:`RolloutSource` over a :class:`~dexforge.sim.BatchSim` with model-written callables.

    Observation = :func:`dexforge.sim.gym_env.observe` (with ``obs_extra_fn``). Success and failure come from
    ``evaluate_fn(sim) -> {"success", "fail"}``; an episode is truncated after ``episode_steps`` steps.
    States are ``sim.get_state()`` rows (``mjSTATE_INTEGRATION``; restore with ``sim.set_state``).
    """

    def __init__(self, sim, *, evaluate_fn, reward_fn=None, obs_extra_fn=None, episode_steps: int | None = None):
        import gymnasium as gym

        from dexforge.sim.gym_env import observe

        self.sim = sim
        self.num_envs = sim.num_envs
        self._observe = lambda: observe(sim, obs_extra_fn)
        self.reward_fn, self.evaluate_fn = reward_fn, evaluate_fn
        cfg = getattr(getattr(sim, "scene", None), "config", None)
        self.episode_steps = int(episode_steps or (cfg.sim.episode_steps if cfg is not None else 200))
        dim = self._observe().shape[1]
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (sim.action_dim,), np.float32)

    def reset(self, env_ids, seed: int | None = None):
        ids = np.asarray(env_ids, dtype=np.int64).reshape(-1)
        self.sim.reset(ids, seed=seed)
        return self._observe()[ids], self.sim.get_state()[ids]

    def step(self, actions) -> StepOutput:
        sim = self.sim
        a = np.asarray(actions, dtype=float).reshape(self.num_envs, -1)
        sim.step(a)
        reward = np.zeros(self.num_envs)
        infos: dict[str, np.ndarray] = {}
        if self.reward_fn is not None:
            out = self.reward_fn(sim, a)
            total, _terms = out if isinstance(out, tuple) else (out, {})
            reward = np.asarray(total, dtype=float).reshape(self.num_envs)
        ev = self.evaluate_fn(sim)
        success = np.asarray(ev["success"], dtype=bool).reshape(self.num_envs)
        fail = np.asarray(ev.get("fail", np.zeros(self.num_envs, bool)), dtype=bool).reshape(self.num_envs)
        terminated = success | fail
        truncated = (sim.episode_step >= self.episode_steps) & ~terminated
        return StepOutput(self._observe(), reward, terminated, truncated, success, sim.get_state(), infos)


def mj_full_state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The ``mjSTATE_FULLPHYSICS`` vector of ``data`` [S] (restore with :func:`mj_restore_state`)."""
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    out = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, out, spec)
    return out


def mj_restore_state(model: mujoco.MjModel, data: mujoco.MjData, state: np.ndarray) -> None:
    """Set a ``mjSTATE_FULLPHYSICS`` vector from :func:`mj_full_state` and recompute derived quantities."""
    mujoco.mj_setState(model, data, np.asarray(state, dtype=np.float64), mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(model, data)


# ------------------------------------------------------------------------------------------------ collect


@dataclass
class CollectResult:
    """Outcome of :func:`collect`."""

    episodes: list[EpisodeRecord]
    """The successful episodes (at most ``n_success``)."""
    env_steps: int
    """World-steps taken in total: successful, failed and unfinished episodes."""
    success_steps: int
    """World-steps inside the kept successful episodes."""
    n_success: int
    n_failed: int
    complete: bool
    """True when ``n_success`` successful episodes were reached within ``max_env_steps``."""

    @property
    def success_rate(self) -> float:
        done = self.n_success + self.n_failed
        return self.n_success / done if done else 0.0


def collect(source: RolloutSource, policy: Policy, n_success: int, *, max_env_steps: int | None = None,
            seed: int | None = None) -> CollectResult:
    """Roll ``policy`` out in all worlds of ``source`` until ``n_success`` successful episodes exist.

    Worlds are reset when their episode ends. Stops early (``complete=False``) after ``max_env_steps``
    world-steps. Only successful episodes are returned, in completion order, truncated to ``n_success``.
    """
    if n_success < 1:
        raise ConfigError("must be >= 1", "n_success")
    n = source.num_envs
    rec = EpisodeRecorder(n)
    all_ids = np.arange(n)
    obs, states = source.reset(all_ids, seed=seed)
    rec.begin(all_ids, obs, states)
    obs = np.array(obs)
    while rec.n_success < n_success and (max_env_steps is None or rec.env_steps < max_env_steps):
        actions = np.asarray(policy(obs))
        out = source.step(actions)
        rec.step(actions, out.observations, out.rewards, out.terminated, out.truncated, out.states, out.success,
                 out.infos)
        obs = np.array(out.observations)
        done = np.flatnonzero(np.asarray(out.terminated) | np.asarray(out.truncated))
        if len(done):
            o, s = source.reset(done)
            rec.begin(done, o, s)
            obs[done] = o
    episodes = rec.episodes[:n_success]
    return CollectResult(
        episodes=episodes,
        env_steps=rec.env_steps,
        success_steps=sum(e.length for e in episodes),
        n_success=rec.n_success,
        n_failed=rec.n_failed,
        complete=rec.n_success >= n_success,
    )


# ------------------------------------------------------------------------------------------------- Minari


def _buffers(episodes: list[EpisodeRecord]):
    from minari.data_collector import EpisodeBuffer

    out = []
    for i, ep in enumerate(episodes):
        t = ep.length
        if ep.observations.shape[0] != t + 1 or any(len(v) != t + 1 for v in ep.infos.values()):
            raise DatasetError(f"episode {i}: observations and infos need {t + 1} entries (T + 1) for {t} actions")
        out.append(
            EpisodeBuffer(
                id=i,
                seed=ep.seed,
                observations=np.asarray(ep.observations),
                actions=np.asarray(ep.actions),
                rewards=list(map(float, ep.rewards)),
                terminations=list(map(bool, ep.terminations)),
                truncations=list(map(bool, ep.truncations)),
                infos={k: np.asarray(v) for k, v in ep.infos.items()},
            )
        )
    return out


def datasets_root() -> Path:
    """Where Minari keeps local datasets: ``$MINARI_DATASETS_PATH`` or ``~/.minari/datasets``."""
    return Path(os.environ.get("MINARI_DATASETS_PATH") or Path.home() / ".minari" / "datasets")


def export_minari(
    dataset_id: str,
    episodes: list[EpisodeRecord],
    *,
    observation_space,
    action_space,
    task: str = "",
    algorithm_name: str = "dexforge",
    env_steps: int | None = None,
    description: str | None = None,
    extra_metadata: dict[str, Any] | None = None,
    data_format: str = "hdf5",
):
    """Write ``episodes`` as the Minari dataset ``dataset_id`` and return the loaded ``MinariDataset``.

    The dataset is built under a temporary datasets root next to the real one and moved into place with
    one rename, so a crash never leaves a partial dataset under ``dataset_id``. Metadata (readable via
    ``dataset.storage.metadata``): ``dexforge_task``, ``dexforge_env_steps``, ``dexforge_success_count``,
    ``dexforge_episode_steps`` plus ``extra_metadata`` (keys prefixed ``dexforge_``).
    Raises :class:`DatasetError` when the id exists or ``episodes`` is empty.
    """
    minari = require("minari", "data")
    require("h5py" if data_format == "hdf5" else "pyarrow", "data")
    from minari.utils import parse_dataset_id

    if not episodes:
        raise DatasetError(f"no episodes to write to '{dataset_id}'; collect at least one successful episode")
    root = datasets_root()
    final = root / dataset_id
    if final.exists():
        raise DatasetError(f"Minari dataset '{dataset_id}' already exists at {final}; pick a new id or version")
    namespace = parse_dataset_id(dataset_id)[0]
    root.mkdir(parents=True, exist_ok=True)
    buffers = _buffers(episodes)  # validates shapes before anything touches the disk
    tmp_root = Path(tempfile.mkdtemp(prefix=".dexforge-tmp-", dir=root))
    old_env = os.environ.get("MINARI_DATASETS_PATH")
    try:
        os.environ["MINARI_DATASETS_PATH"] = str(tmp_root)
        ds = minari.create_dataset_from_buffers(
            dataset_id=dataset_id,
            buffer=buffers,
            observation_space=observation_space,
            action_space=action_space,
            algorithm_name=algorithm_name,
            description=description or f"dexforge trajectories: {task}",
            data_format=data_format,
        )
        meta = {
            "dexforge_task": task,
            "dexforge_env_steps": int(env_steps if env_steps is not None else sum(e.length for e in episodes)),
            "dexforge_success_count": int(sum(e.success for e in episodes)),
            "dexforge_episode_steps": int(sum(e.length for e in episodes)),
        }
        meta.update({f"dexforge_{k}": v for k, v in (extra_metadata or {}).items()})
        ds.storage.update_metadata(meta)
        del ds
        if old_env is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old_env
        if namespace is not None and not (root / namespace).exists():
            from minari.namespace import create_namespace

            create_namespace(namespace)
        final.parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp_root / dataset_id, final)  # the one step that makes the dataset visible
    finally:
        if old_env is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old_env
        shutil.rmtree(tmp_root, ignore_errors=True)
    return minari.load_dataset(dataset_id)
