"""Keypoints attached to their bodies, tracked through the batched simulation: world positions ``[N, K, 3]``.

A keypoint's world position is ``p_body + R_body @ local``; the loop runs over the objects that carry
keypoints (a handful), never over worlds.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dexforge.keypoints.proposal import TABLE, KeypointSet
from dexforge.utils.quat import quat_rotate


class KeypointTracker:
    """World positions of a :class:`KeypointSet` in every world of a :class:`~dexforge.sim.BatchSim`."""

    def __init__(self, kps: KeypointSet):
        self.kps = kps
        self._groups = {}
        for name in dict.fromkeys(kps.objects):
            self._groups[name] = np.asarray([i for i, o in enumerate(kps.objects) if o == name], dtype=np.int64)

    def world(self, sim) -> np.ndarray:
        """Keypoint positions [N, K, 3] in every world of ``sim``."""
        out = np.zeros((sim.num_envs, len(self.kps), 3))
        for name, rows in self._groups.items():
            loc = self.kps.local[rows]  # [k, 3]
            if name == TABLE:
                out[:, rows] = loc[None]
                continue
            pose = sim.object_pose(name)  # [N, 7]
            q = np.repeat(pose[:, None, 3:], len(rows), 1)  # [N, k, 4]
            out[:, rows] = pose[:, None, :3] + quat_rotate(q, np.broadcast_to(loc, (sim.num_envs, *loc.shape)))
        return out

    def world_from_data(self, built, data: mujoco.MjData) -> np.ndarray:
        """Keypoint positions [K, 3] in one MjData of the scene (rendering, the model's input)."""
        out = np.zeros((len(self.kps), 3))
        for name, rows in self._groups.items():
            loc = self.kps.local[rows]
            if name == TABLE:
                out[rows] = loc
                continue
            b = built.objects[name].body_id
            out[rows] = data.xpos[b] + loc @ data.xmat[b].reshape(3, 3).T
        return out

    def as_dict(self, points: np.ndarray) -> dict[str, np.ndarray]:
        """{id: [x, y, z]} for one world's points [K, 3] (the keypoint program's input)."""
        return {k: np.asarray(points[i], dtype=float).copy() for i, k in enumerate(self.kps.ids)}
