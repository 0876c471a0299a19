"""Episodes and Minari export (the one collection path is the GenDexHand chain,
:mod:`dexforge.recipes.gendexhand_collect`: chained stage rollouts -> :class:`EpisodeRecord` -> here).

* :class:`EpisodeRecord`: one episode in Minari's layout; :func:`mj_full_state` / :func:`mj_restore_state`
  give and restore the ``mjSTATE_FULLPHYSICS`` vector of a plain ``MjData``;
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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from dexforge.errors import DexforgeError, require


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
