"""Trajectory datasets: collection from scripted demonstrators, npz storage, Minari loading, windows."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dexforge.errors import ConfigError, DexforgeError


@dataclass
class TrajectoryDataset:
    """Episodes of planner states and actions (ragged, stored padded)."""

    env: str
    """Env key (door|hammer|pen|relocate|block)."""
    states: np.ndarray
    """[N, T+1, S] planner states (s_0 .. s_T), padded by repeating the last state."""
    actions: np.ndarray
    """[N, T, A] normalized actions, padded with the last action."""
    lengths: np.ndarray
    """[N] number of valid actions per episode."""
    success: np.ndarray
    """[N] bool, episode reached the training goal."""
    source: str = "scripted"
    """Where the data came from: scripted | minari:<id>."""

    def __post_init__(self):
        if self.states.ndim != 3 or self.actions.ndim != 3:
            raise DexforgeError("states must be [N, T+1, S] and actions [N, T, A]")
        if self.states.shape[1] != self.actions.shape[1] + 1:
            raise DexforgeError("states need exactly one more step than actions")

    @property
    def state_dim(self) -> int:
        return int(self.states.shape[-1])

    @property
    def action_dim(self) -> int:
        return int(self.actions.shape[-1])

    def save(self, path: str | os.PathLike) -> Path:
        import io

        from dexforge.utils.io import atomic_write_bytes

        buf = io.BytesIO()
        np.savez_compressed(buf, env=self.env, states=self.states, actions=self.actions, lengths=self.lengths,
                            success=self.success, source=self.source)
        return atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | os.PathLike) -> TrajectoryDataset:
        path = Path(path)
        if path.is_dir():
            path = path / "demos.npz"
        if not path.exists():
            raise ConfigError(f"no dataset at {path}; create one with `dexforge diffuse demos --out DIR`", path="--data")
        z = np.load(path, allow_pickle=False)
        return cls(env=str(z["env"]), states=z["states"], actions=z["actions"], lengths=z["lengths"],
                   success=z["success"], source=str(z["source"]))

    def windows(self, horizon: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All length-``horizon`` windows: states [M, H, S], actions [M, H, A], start indices [M, 2]."""
        S, A, idx = [], [], []
        T = self.actions.shape[1]
        for i, n in enumerate(self.lengths):
            for t in range(0, int(n)):
                st = np.arange(t, t + horizon)
                st = np.minimum(st, T)  # pad with the last state
                S.append(self.states[i, st])
                A.append(self.actions[i, np.minimum(st, T - 1)])
                idx.append((i, t))
        return np.stack(S), np.stack(A), np.asarray(idx)


def collect_door_demos(n_episodes: int = 40, goal: float = 1.57, noise: float = 0.0, seed: int = 0,
                       episode_steps: int = 200, keep_failures: bool = False) -> tuple[TrajectoryDataset, dict]:
    """Run the scripted door controller; returns the dataset and stats (attempts, success rate)."""
    from dexforge.diffusion.envs import make_env, obs_to_state
    from dexforge.diffusion.scripted import DoorScript, DoorScriptConfig

    e = make_env("door", max_episode_steps=episode_steps)
    rng = np.random.default_rng(seed)
    S, A, L, ok, finals = [], [], [], [], []
    attempts = 0
    for ep in range(n_episodes):
        obs, _ = e.reset(seed=seed * 100_000 + ep)
        cfg = DoorScriptConfig(goal=goal + rng.uniform(-0.05, 0.05), noise=noise,
                               arm_rate=float(rng.uniform(0.04, 0.06)))
        pol = DoorScript(e, cfg, rng)
        states, actions = [obs_to_state("door", obs)], []
        for _ in range(episode_steps):
            a = pol.act()
            obs, _, term, trunc, _ = e.step(a)
            actions.append(a)
            states.append(obs_to_state("door", obs))
            if term or trunc:
                break
        attempts += 1
        hinge = float(e.unwrapped.data.qpos[28])
        finals.append(hinge)
        success = abs(hinge - goal) <= 0.25
        if success or keep_failures:
            S.append(np.stack(states))
            A.append(np.stack(actions))
            L.append(len(actions))
            ok.append(success)
    e.close()
    if not S:
        raise DexforgeError("the scripted door controller produced no successful demonstration; "
                            "rerun with more --episodes or --keep-failures")
    ds = _pad(S, A, L, ok, env="door", source="scripted")
    stats = {"attempts": attempts, "kept": len(S), "success_rate": float(np.mean([abs(h - goal) <= 0.25 for h in finals])),
             "final_hinge_mean": float(np.mean(finals)), "final_hinge_std": float(np.std(finals))}
    return ds, stats


def _pad(S, A, L, ok, env: str, source: str) -> TrajectoryDataset:
    T = max(L)
    sdim, adim = S[0].shape[-1], A[0].shape[-1]
    states = np.zeros((len(S), T + 1, sdim), np.float32)
    actions = np.zeros((len(S), T, adim), np.float32)
    for i, (s, a, n) in enumerate(zip(S, A, L, strict=True)):
        states[i, : n + 1] = s
        states[i, n + 1 :] = s[-1]
        actions[i, :n] = a
        actions[i, n:] = a[-1]
    return TrajectoryDataset(env=env, states=states, actions=actions, lengths=np.asarray(L, np.int64),
                             success=np.asarray(ok, bool), source=source)


def load_minari(dataset_id: str, env: str, root: str | os.PathLike | None = None) -> TrajectoryDataset:
    """Load a local Minari dataset (e.g. ``D4RL/door/expert-v2``) into a :class:`TrajectoryDataset`.

    ``root`` overrides ``MINARI_DATASETS_PATH``; nothing is downloaded."""
    from dexforge.errors import require

    minari = require("minari", "data")
    from dexforge.diffusion.envs import obs_to_state

    if root is not None:
        os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        ds = minari.load_dataset(dataset_id, download=False)
    except Exception as exc:  # minari raises several types for a missing local dataset
        raise ConfigError(f"Minari dataset '{dataset_id}' not found locally under "
                          f"{os.environ.get('MINARI_DATASETS_PATH', '~/.minari/datasets')}: {exc}", path="--minari") from exc
    S, A, L, ok = [], [], [], []
    for ep in ds.iterate_episodes():
        obs = ep.observations
        states = obs_to_state(env, obs)  # [T+1, S]
        acts = np.asarray(ep.actions, np.float32)
        S.append(states)
        A.append(acts)
        L.append(len(acts))
        info = getattr(ep, "infos", None) or {}
        succ = info.get("success") if isinstance(info, dict) else None
        ok.append(bool(np.any(succ)) if succ is not None else True)
    if not S:
        raise ConfigError(f"Minari dataset '{dataset_id}' holds no episodes", path="--minari")
    return _pad(S, A, L, ok, env=env, source=f"minari:{dataset_id}")
