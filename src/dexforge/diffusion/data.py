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


@dataclass
class DoorVariety:
    """Perturbations of the 90° door demonstrator. Perturbed attempts are failures of the 90° task; they are
    kept with their labels (``success`` False, the final hinge in the states) when the door was opened."""

    release_prob: float = 0.3
    """Probability that an attempt loses its grip while pulling (``DoorScriptConfig.release_at``)."""
    release_range: tuple[float, float] = (0.15, 1.4)
    """Hinge angles (rad) at which the grip is lost, drawn uniformly."""
    overshoot_prob: float = 0.1
    """Probability that an attempt pulls past 90°: its target is drawn from ``overshoot_range``."""
    overshoot_range: tuple[float, float] = (1.75, 2.0)
    """Targets (rad) of overshooting attempts."""
    aim_prob: float = 0.3
    """Probability that an attempt is aimed at a partial (or over-) opening: its target is drawn from
    ``aim_range`` and held (a failure of the 90° task, kept with that label)."""
    aim_range: tuple[float, float] = (0.35, 2.0)
    """Targets (rad) of aimed attempts."""
    pause_prob: float = 0.015
    """Every attempt: per pulling step, the probability of a hesitation pause (``DoorScriptConfig.pause_prob``)."""
    pull_speed: tuple[float, float] = (0.03, 0.06)
    """Every attempt: its pull speed (rad per step, ``DoorScriptConfig.pull_speed``), drawn uniformly."""
    opened: float = 0.2
    """A failed attempt is kept only if the hinge passed this angle (rad); attempts that never unlatched
    the door are dropped."""


def door_episode_plan(variety: DoorVariety | None, goal: float, goal_jitter: float,
                      rng: np.random.Generator) -> tuple[str, float, dict]:
    """(kind, target, script overrides) of one attempt: ``clean`` (target ``goal`` ± ``goal_jitter``),
    ``release`` (clean target, grip lost at a random angle: ``release_at``), ``overshoot`` or ``aimed``
    (target from ``aim_range``); with ``variety`` every attempt also gets hesitation pauses and a random
    pull speed."""
    target = goal + float(rng.uniform(-goal_jitter, goal_jitter))
    if variety is None:
        return "clean", target, {}
    u = float(rng.random())
    over = {"pause_prob": variety.pause_prob, "pull_speed": float(rng.uniform(*variety.pull_speed))}
    if u < variety.release_prob:
        return "release", target, {**over, "release_at": float(rng.uniform(*variety.release_range))}
    if u < variety.release_prob + variety.overshoot_prob:
        return "overshoot", float(rng.uniform(*variety.overshoot_range)), over
    if u < variety.release_prob + variety.overshoot_prob + variety.aim_prob:
        return "aimed", float(rng.uniform(*variety.aim_range)), over
    return "clean", target, over


def collect_door_demos(n_episodes: int = 40, goal: float = 1.57, noise: float = 0.0, seed: int = 0,
                       episode_steps: int = 200, keep_failures: bool = False, goal_jitter: float = 0.1,
                       tol: float = 0.05, hold_steps: int = 20, script: dict | None = None,
                       variety: DoorVariety | None = None) -> tuple[TrajectoryDataset, dict]:
    """Run the scripted door controller; returns the dataset and stats.

    With ``variety`` some attempts are perturbed (:class:`DoorVariety`: grip loss while pulling, pulling
    past 90°) and every attempt that opened the door is kept with its label (reach-and-hold of the 90°
    target or not), so the data holds partial openings and over-openings next to the 90° successes; the
    stats then count attempts and kept demos per kind and the kept finals per evaluation-goal band.

    Each episode's target is ``goal + U(-goal_jitter, goal_jitter)`` (the training distribution stays
    "90°", with hinge-goal variation inside it). An episode succeeds when the hinge is within ``tol`` of
    *its* target at the end and over the last ``hold_steps`` steps (opened to the goal and held there);
    only successes are kept unless ``keep_failures``. ``script`` overrides :class:`DoorScriptConfig` fields.
    Stats: attempts, kept, success_rate (the criterion above), success_rate_task (final hinge within the
    task tolerance 0.25 rad of ``goal``), final hinge mean/std, final error |hinge - target| mean/max over
    the kept demos, first step within ``tol`` of the target (mean over successes).
    """
    from dexforge.diffusion.envs import make_env, obs_to_state
    from dexforge.diffusion.scripted import DoorScript, DoorScriptConfig

    if tol <= 0 or goal_jitter < 0 or hold_steps < 1:
        raise ConfigError("collect_door_demos needs tol > 0, goal_jitter >= 0 and hold_steps >= 1")
    e = make_env("door", max_episode_steps=episode_steps)
    rng = np.random.default_rng(seed)
    S, A, L, ok = [], [], [], []
    finals, errs, reach, kept_err, kinds, kept_final = [], [], [], [], [], []
    for ep in range(n_episodes):
        obs, _ = e.reset(seed=seed * 100_000 + ep)
        kind, target, over = door_episode_plan(variety, goal, goal_jitter, rng)
        cfg = DoorScriptConfig(goal=target, noise=noise, **{**over, **(script or {})})
        pol = DoorScript(e, cfg, rng)
        states, actions, hinge = [obs_to_state("door", obs)], [], []
        for _ in range(episode_steps):
            a = pol.act()
            obs, _, term, trunc, _ = e.step(a)
            actions.append(a)
            states.append(obs_to_state("door", obs))
            hinge.append(float(e.unwrapped.data.qpos[28]))
            if term or trunc:
                break
        h = np.asarray(hinge)  # [T]
        finals.append(h[-1])
        errs.append(abs(h[-1] - target))
        success = kind == "clean" and bool(np.all(np.abs(h[-hold_steps:] - target) <= tol))
        inside = np.nonzero(np.abs(h - target) <= tol)[0]
        if success:
            reach.append(int(inside[0]))
        keep = success or keep_failures or (variety is not None and float(h.max()) >= variety.opened)
        kinds.append((kind, keep))
        if keep:
            kept_final.append(h[-1])
            S.append(np.stack(states))
            A.append(np.stack(actions))
            L.append(len(actions))
            ok.append(success)
            kept_err.append(errs[-1])
    e.close()
    if not S:
        raise DexforgeError("the scripted door controller produced no successful demonstration; "
                            "rerun with more --episodes or --keep-failures")
    ds = _pad(S, A, L, ok, env="door", source="scripted")
    fin = np.asarray(finals)
    stats = {"attempts": n_episodes, "kept": len(S), "success_rate": len(reach) / n_episodes,
             "success_rate_task": float(np.mean(np.abs(fin - goal) <= 0.25)),
             "final_hinge_mean": float(fin.mean()), "final_hinge_std": float(fin.std()),
             "kept_final_error_mean": float(np.mean(kept_err)), "kept_final_error_max": float(np.max(kept_err)),
             "reach_step_mean": float(np.mean(reach)) if reach else None,
             "goal": goal, "goal_jitter": goal_jitter, "tol": tol, "hold_steps": hold_steps}
    if variety is not None:
        from dataclasses import asdict

        kf = np.asarray(kept_final)  # [kept] final hinge of the kept demos
        stats["variety"] = asdict(variety)
        stats["attempts_by_kind"] = {k: sum(1 for x, _ in kinds if x == k) for k in ("clean", "release", "overshoot", "aimed")}
        stats["kept_by_kind"] = {k: sum(1 for x, kp in kinds if x == k and kp) for k in ("clean", "release", "overshoot", "aimed")}
        stats["kept_final_hinge_hist"] = door_goal_bands(kf)
    return ds, stats


def collect_door_noise_transitions(n_episodes: int, seed: int = 500,
                                   noises: tuple[float, ...] = (0.05, 0.1, 0.2)) -> TrajectoryDataset:
    """Scripted door attempts with Gaussian action noise (std ``noises``, equal shares), every attempt kept.
    Their transitions train only the dynamics models (``train_all(..., dyn_data=)``): measured, T trained on
    the demonstrations alone predicts 0.010 rad of hinge motion per step on noisy-action transitions where the
    door moves 0.0004 rad (its one-step error is then worse than "no change"); with these it is 0.0012."""
    parts = []
    for k, nz in enumerate(noises):
        m = n_episodes // len(noises) + (1 if k < n_episodes % len(noises) else 0)
        if m:
            parts.append(collect_door_demos(m, seed=seed + k, noise=nz, keep_failures=True)[0])
    S = [p.states[i, : p.lengths[i] + 1] for p in parts for i in range(len(p.lengths))]
    A = [p.actions[i, : p.lengths[i]] for p in parts for i in range(len(p.lengths))]
    return _pad(S, A, [len(a) for a in A], [False] * len(A), env="door", source="scripted+noise")


DOOR_EVAL_GOALS = {"30": 0.5236, "50": 0.8727, "70": 1.2217, "90": 1.5708, "110": 1.9199, "close": 0.0}
"""Door evaluation goals (deg label -> rad); success is |final hinge - goal| <= 0.25 rad."""


def door_goal_bands(finals: np.ndarray, tol: float = 0.25) -> dict[str, int]:
    """How many final hinge angles [N] fall inside each evaluation goal's success band (bands overlap)."""
    f = np.asarray(finals, dtype=np.float64)
    return {k: int(np.sum(np.abs(f - g) <= tol)) for k, g in DOOR_EVAL_GOALS.items()}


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
