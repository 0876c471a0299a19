"""Collection: chained rollouts from fresh resets until N successful whole-task episodes, exported as a
Minari dataset (:func:`dexforge.learn.datasets.export_minari`). This is the one trajectory-collection path of
the GenDexHand pipeline (``dexforge collect``, ``dexforge run``)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from dexforge.recipes.gendexhand import COLLECT_RESET_OFFSET, PolicyError, TaskRunner


def collect(runner: TaskRunner, n_success: int, dataset_id: str, *, max_episodes: int | None = None,
            batch: int | None = None, progress: bool = False,
            max_seconds: float | None = None) -> dict[str, Any]:
    """Chain rollouts until ``n_success`` successful whole-task episodes; export them as a Minari dataset.

    ``batch``: episodes per chain call (default: the sim's worlds); every call starts from fresh resets.
    ``max_seconds``: stop starting new batches after this wall time (``complete`` False if N is not met).
    """
    import gymnasium as gym

    from dexforge.learn.datasets import EpisodeRecord, export_minari

    t0 = time.perf_counter()
    episodes: list[EpisodeRecord] = []
    env_steps, tried = 0, 0
    limit = max_episodes or max(4 * n_success, runner.sim.num_envs)
    batch = max(int(batch or runner.sim.num_envs), 1)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_success, desc="collect", unit="ep")
    while len(episodes) < n_success and tried < limit:
        if max_seconds is not None and time.perf_counter() - t0 > max_seconds:
            break
        res = runner.chain(min(batch, limit - tried), record=True, reset_offset=COLLECT_RESET_OFFSET + tried)
        env_steps += res["env_steps"]
        tried += res["episodes"]
        before = len(episodes)
        for parts in res["_trajs"].values():
            episodes.append(_join(parts, len(episodes)))
            if len(episodes) >= n_success:
                break
        if bar is not None:
            bar.update(len(episodes) - before)
            bar.set_postfix(tried=tried, env_steps=env_steps)
    if bar is not None:
        bar.close()
    t_roll = time.perf_counter() - t0
    if not episodes:
        raise PolicyError(f"no successful episode in {tried} chained rollouts; train longer before collecting")
    d_obs = episodes[0].observations.shape[1]
    d_act = episodes[0].actions.shape[1]
    lim = runner.sim.robot_joint_limits
    ds = export_minari(
        dataset_id, episodes,
        observation_space=gym.spaces.Box(-np.inf, np.inf, (d_obs,), np.float32),
        action_space=gym.spaces.Box(lim[:, 0].astype(np.float32), lim[:, 1].astype(np.float32), (d_act,), np.float32),
        task=runner.cfg.instruction, env_steps=env_steps,
        extra_metadata={"mode": runner.opts.mode, "action": "joint position targets [J]", "episodes_tried": tried},
    )
    out = {"dataset_id": dataset_id, "episodes": len(episodes), "complete": len(episodes) >= n_success,
           "env_steps": int(env_steps), "episodes_tried": int(tried), "total_episodes": int(ds.total_episodes),
           "rollout_seconds": round(t_roll, 1), "seconds": round(time.perf_counter() - t0, 1),
           "plans": runner.plan_stats()}
    return out



def _join(parts: list[dict[str, np.ndarray]], idx: int):
    """Concatenate per-stage trajectories of one episode into an EpisodeRecord (Minari layout)."""
    from dexforge.learn.datasets import EpisodeRecord

    obs = [parts[0]["obs"]] + [p["obs"][1:] for p in parts[1:]]
    st = [parts[0]["states"]] + [p["states"][1:] for p in parts[1:]]
    acts = np.concatenate([p["targets"] for p in parts if len(p["targets"])])
    rew = np.concatenate([p["rewards"] for p in parts])
    t = len(acts)
    term = np.zeros(t, dtype=bool)
    term[-1] = True
    success = np.zeros(t + 1, dtype=bool)
    success[-1] = True
    return EpisodeRecord(observations=np.concatenate(obs).astype(np.float32), actions=acts.astype(np.float32),
                         rewards=rew, terminations=term, truncations=np.zeros(t, dtype=bool),
                         infos={"state": np.concatenate(st), "success": success}, env_id=idx, seed=None)


