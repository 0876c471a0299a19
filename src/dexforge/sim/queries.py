"""``BatchSim``'s read-only state API: robot, fingertip, palm, object, joint, contact and activation queries.

Every query is a vectorised gather over the batch's ``[N, nstate]`` state (``_qpos``, ``_qvel``, ``_sensordata``,
cached site/body poses), returning ``[N, ...]`` numpy arrays; ``BatchSim`` mixes this class in. Results are
cached per control step (``_cache`` is cleared whenever the state changes).
"""

from __future__ import annotations

import numpy as np

from dexforge.errors import ConfigError
from dexforge.sim.layout import ObjectLayout
from dexforge.utils.quat import quat_rotate


class StateQueries:
    """The state queries of :class:`~dexforge.sim.batch.BatchSim` (see ``docs/env_api.md``)."""

    def _cached(self, key: str, fn):
        v = self._cache.get(key)
        if v is None:
            v = fn()
            self._cache[key] = v
        return v

    @property
    def time(self) -> np.ndarray:
        """Simulated time of each world since its reset (s). [N]"""
        return self._time.copy()

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return self.control_dt

    @property
    def robot_qpos(self) -> np.ndarray:
        """Robot joint positions (rad or m), robot joint order. [N, J]"""
        return self._cached("robot_qpos", lambda: self._qpos[:, self._qadr_slice].copy())

    @property
    def robot_qvel(self) -> np.ndarray:
        """Robot joint velocities (rad/s or m/s). [N, J]"""
        return self._cached("robot_qvel", lambda: self._qvel[:, self._dadr_slice].copy())

    @property
    def robot_qpos_target(self) -> np.ndarray:
        """Current joint position targets. [N, J]"""
        return self.targets.copy()

    @property
    def robot_joint_limits(self) -> np.ndarray:
        """Robot joint limits [J, 2]."""
        return self.layout.joint_range.copy()

    def _site_pose(self, site_ids: np.ndarray, quat_adr: np.ndarray, key: str) -> np.ndarray:
        def fn():
            p = self._site_xpos[:, site_ids]  # [N, S, 3]
            q = self._sensordata[:, quat_adr[:, None] + np.arange(4)]  # [N, S, 4]
            return np.concatenate([p, q], axis=-1)

        return self._cached(key, fn)

    @property
    def fingertip_pose(self) -> np.ndarray:
        """Fingertip site poses (pos m, quat [w,x,y,z]) in the world frame, order ``fingers``. [N, F, 7]"""
        return self._site_pose(self.layout.fingertip_site_ids, self.sensors.tip_quat_adr, "tips")

    @property
    def fingertip_pos(self) -> np.ndarray:
        """Fingertip positions, world frame (m). [N, F, 3]"""
        return self._cached("tip_pos", lambda: self._site_xpos[:, self.layout.fingertip_site_ids])

    @property
    def fingers(self) -> tuple[str, ...]:
        """Finger names of the fingertip axis F."""
        return self.layout.fingers

    @property
    def palm_pose(self) -> np.ndarray:
        """Palm site pose (z axis points out of the palm). [N, 7]"""
        return self._site_pose(
            np.array([self.layout.palm_site_id]), np.array([self.sensors.palm_quat_adr]), "palm"
        )[:, 0]

    @property
    def palm_pos(self) -> np.ndarray:
        """Palm centre, world frame (m). [N, 3]"""
        return self.palm_pose[:, :3]

    @property
    def palm_quat(self) -> np.ndarray:
        """Palm orientation [w, x, y, z]. [N, 4]"""
        return self.palm_pose[:, 3:]

    @property
    def ee_pose(self) -> np.ndarray:
        """End-effector site pose driven by ``ee_delta`` control. [N, 7]"""
        return self._site_pose(np.array([self.layout.ee_site_id]), np.array([self.sensors.ee_quat_adr]), "ee")[:, 0]

    @property
    def object_names(self) -> tuple[str, ...]:
        return tuple(self.layout.objects)

    def _obj(self, name: str) -> ObjectLayout:
        try:
            return self.layout.objects[name]
        except KeyError:
            raise ConfigError(
                f"no object '{name}' in the scene (objects: {', '.join(self.layout.objects) or 'none'})"
            ) from None

    def object_pose(self, name: str) -> np.ndarray:
        """Object origin pose (pos m, quat [w,x,y,z]), world frame. [N, 7]"""
        o = self._obj(name)
        return self._cached(
            f"pose/{name}", lambda: np.concatenate([self._xpos[:, o.body_id], self._xquat[:, o.body_id]], -1)
        )

    def object_pos(self, name: str) -> np.ndarray:
        """Object origin position (m). [N, 3]"""
        return self.object_pose(name)[:, :3]

    def object_quat(self, name: str) -> np.ndarray:
        """Object orientation [w, x, y, z]. [N, 4]"""
        return self.object_pose(name)[:, 3:]

    def object_linvel(self, name: str) -> np.ndarray:
        """Linear velocity of the object origin, world frame (m/s); zeros for fixed objects. [N, 3]"""
        o = self._obj(name)
        if o.free_dof_adr is None:
            return np.zeros((self.num_envs, 3))
        a = o.free_dof_adr
        return self._qvel[:, a : a + 3].copy()

    def object_angvel(self, name: str) -> np.ndarray:
        """Angular velocity, world frame (rad/s); zeros for fixed objects. [N, 3]"""
        o = self._obj(name)
        if o.free_dof_adr is None:
            return np.zeros((self.num_envs, 3))
        a = o.free_dof_adr
        return quat_rotate(self._xquat[:, o.body_id], self._qvel[:, a + 3 : a + 6])

    def _joint(self, name: str, joint: str):
        o = self._obj(name)
        try:
            return o.joints[joint]
        except KeyError:
            raise ConfigError(
                f"object '{name}' has no joint '{joint}' (joints: {', '.join(o.joints) or 'none'})"
            ) from None

    def joint_names(self, name: str) -> tuple[str, ...]:
        """Internal (articulated/functional) joints of an object."""
        return tuple(self._obj(name).joints)

    def joint_qpos(self, name: str, joint: str) -> np.ndarray:
        """Articulated joint position of an object (rad or m). [N]"""
        return self._qpos[:, self._joint(name, joint).qpos_adr].copy()

    def joint_qvel(self, name: str, joint: str) -> np.ndarray:
        """Articulated joint velocity (rad/s or m/s). [N]"""
        return self._qvel[:, self._joint(name, joint).dof_adr].copy()

    def joint_limits(self, name: str, joint: str) -> np.ndarray:
        """Articulated joint limits [2] (low, high)."""
        return np.asarray(self._joint(name, joint).range, dtype=float).copy()

    def handle_pos(self, name: str, joint: str | None = None) -> np.ndarray:
        """World position of the handle link of ``joint`` (default: the first joint with a handle). [N, 3]"""
        o = self._obj(name)
        js = [o.joints[joint]] if joint is not None else [j for j in o.joints.values() if j.handle_body_id is not None]
        if joint is not None:
            self._joint(name, joint)
        if not js or js[0].handle_body_id is None:
            raise ConfigError(f"object '{name}' has no handle link" + (f" for joint '{joint}'" if joint else ""))
        return self._xpos[:, js[0].handle_body_id].copy()

    def site_pos(self, name: str, key: str) -> np.ndarray:
        """World position of a functional site (``activation``, ``effector``...) of an object. [N, 3]"""
        o = self._obj(name)
        if key not in o.site_ids:
            raise ConfigError(f"object '{name}' has no site '{key}' (sites: {', '.join(o.site_ids) or 'none'})")
        return self._site_xpos[:, o.site_ids[key]].copy()

    def contact_force_vectors(self, name: str) -> np.ndarray:
        """Net contact force of each finger group on object ``name``, world frame (N). [N, 6, 3]"""
        o = self.sensors.object_names.index(self._obj(name).name)

        def fn():
            adr = (self.sensors.force_adr[o][:, None] + np.arange(3)).ravel()  # [3K]
            f = self._sensordata[:, adr].reshape(self.num_envs, -1, 3)  # [N, K, 3]
            return np.einsum("gk,nkd->ngd", self._group_onehot, f)  # [N, 6, 3]

        return self._cached(f"cf/{name}", fn)

    def contact_forces(self, name: str) -> np.ndarray:
        """Contact force magnitude per finger group (th, ff, mf, rf, lf, palm) with object ``name`` (N). [N, 6]"""
        return np.linalg.norm(self.contact_force_vectors(name), axis=-1)

    def penetration(self, name: str | None = None) -> np.ndarray:
        """Deepest robot-object interpenetration (m, >= 0); ``name=None``: over every object. [N]"""
        if name is None:
            if not self.layout.objects:
                return np.zeros(self.num_envs)
            return np.max(np.stack([self.penetration(n) for n in self.layout.objects], -1), -1)
        o = self.sensors.object_names.index(self._obj(name).name)
        return np.maximum(-self._sensordata[:, self.sensors.dist_adr[o]], 0.0)

    def activated(self, name: str) -> np.ndarray:
        """Functional object's activation state (trigger pulled, button pressed...). bool[N]"""
        o = self._obj(name)
        if o.activation is None:
            raise ConfigError(f"object '{name}' is not a functional object with an activation joint")
        adr, thr, rest = o.activation
        return np.abs(self._qpos[:, adr] - rest) >= thr
