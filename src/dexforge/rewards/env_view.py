"""The object model-written reward / success / observation code receives as ``env``.

:class:`EnvView` mirrors the :class:`~dexforge.sim.BatchSim` state API (``docs/env_api.md``) as CPU
``torch`` tensors sharing the simulator's memory, and adds what a stage needs on top of it:

* ``start_*`` accessors: the value at the start of each world's current episode (per-episode caches that
  the view keeps, so generated code never has to detect resets itself);
* ``target_pos`` / ``target_quat``: the stage's target palm pose when the stage has one (resolved per world);
* ``episode_step``, ``num_envs``, ``dt``, ``device``.

The same view runs over a live sim or a :class:`StateSnapshot` (plain arrays, picklable) so validation
can replay recorded states.
"""

from __future__ import annotations

from typing import Any

import numpy as np

ENV_API = """\
`env` (batched over N worlds; every array is a CPU torch tensor, float64 unless noted):
- env.num_envs: int N; env.dt: float control period (s); env.device: "cpu"
- env.episode_step: [N] int64 control steps since each world's episode started
- env.robot_qpos / env.robot_qvel / env.robot_qpos_target: [N, J] robot joints (rad or m)
- env.robot_joint_limits: [J, 2]; env.joint_groups: dict group name -> list of joint indices
  (groups: arm, hand, wrist, thumb, index, middle, ring, little where the robot has them)
- env.fingertip_pos: [N, F, 3] fingertip positions (F fingers, order env.fingers: thumb, index, ...)
- env.palm_pos: [N, 3]; env.palm_quat: [N, 4] ([w, x, y, z]); the palm z axis points out of the palm
- env.object_names: tuple of scene object names
- env.object_pos(name): [N, 3]; env.object_quat(name): [N, 4]; env.object_linvel(name) / env.object_angvel(name): [N, 3]
- env.joint_names(name): internal joints of an articulated object; env.joint_qpos(name, joint): [N];
  env.joint_qvel(name, joint): [N]; env.joint_limits(name, joint): [2] (low, high)
- env.handle_pos(name, joint=None): [N, 3] world position of the handle of an articulated object
- env.site_pos(name, key): [N, 3] functional site ("activation", "effector") of a tool/appliance
- env.activated(name): bool [N] functional object's activation (button pressed, trigger pulled)
- env.contact_forces(name): [N, 6] contact force magnitude (N) per hand group on object `name`,
  groups in order th, ff, mf, rf, lf, palm
- env.penetration(name=None): [N] deepest robot-object interpenetration (m, >= 0)
- per-episode caches (value when the current episode of each world started):
  env.start_object_pos(name): [N, 3]; env.start_object_quat(name): [N, 4];
  env.start_joint_qpos(name, joint): [N]; env.start_palm_pos: [N, 3]; env.start_robot_qpos: [N, J]
- env.streak(key, cond): [N] int64 consecutive control steps (this one included) the bool [N] condition
  `cond` has held in each world's current episode (per-key counter; calling twice in a step is harmless)
- env.has_target: bool; env.target_pos: [N, 3], env.target_quat: [N, 4] the stage's target palm pose
  (only when env.has_target)
"""
"""Environment description placed in the reward / success / observation prompts."""

PATTERNS = """\
Useful vectorised patterns:
- distance: `torch.linalg.norm(a - b, dim=-1)` -> [N]
- fingertips to a point p [N, 3]: `torch.linalg.norm(env.fingertip_pos - p[:, None, :], dim=-1)` -> [N, F]
- orientation error: `d = (q1 * q2).sum(-1).abs().clamp(1e-8, 1 - 1e-8); ang = 2 * torch.arccos(d)`
- lift height: `env.object_pos("apple")[:, 2] - env.start_object_pos("apple")[:, 2]`
- fingers touching: `(env.contact_forces("apple")[:, :5] > 0.05).sum(-1)` -> [N] number of finger groups
- joint progress: `(env.joint_qpos(o, j) - lo) / (hi - lo)` with `lo, hi = env.joint_limits(o, j)`
- "for 0.5 s": `env.streak("hold", cond) >= round(0.5 / env.dt)`
"""


def _t(x):
    import torch

    a = np.asarray(x)
    if not a.flags.writeable or not a.flags.c_contiguous:
        a = np.ascontiguousarray(a).copy()
    return torch.from_numpy(a)


class StateSnapshot:
    """Plain-array copy of everything :class:`EnvView` reads, for one moment of N worlds (picklable)."""

    def __init__(self, arrays: dict[str, np.ndarray], meta: dict[str, Any]):
        self.arrays = arrays
        self.meta = meta

    @classmethod
    def capture(cls, sim) -> StateSnapshot:
        """Copy the state API of a :class:`~dexforge.sim.BatchSim` now."""
        a: dict[str, np.ndarray] = {
            "robot_qpos": sim.robot_qpos.copy(), "robot_qvel": sim.robot_qvel.copy(),
            "robot_qpos_target": sim.robot_qpos_target.copy(), "fingertip_pos": np.array(sim.fingertip_pos),
            "palm_pose": np.array(sim.palm_pose), "episode_step": sim.episode_step.copy(),
            "penetration": sim.penetration(),
        }
        joints: dict[str, tuple[str, ...]] = {}
        limits: dict[str, list[float]] = {}
        handles: list[str] = []
        sites: dict[str, list[str]] = {}
        functional: list[str] = []
        for o in sim.object_names:
            a[f"pose/{o}"] = np.array(sim.object_pose(o))
            a[f"linvel/{o}"] = sim.object_linvel(o)
            a[f"angvel/{o}"] = sim.object_angvel(o)
            a[f"cf/{o}"] = sim.contact_forces(o)
            a[f"pen/{o}"] = sim.penetration(o)
            joints[o] = sim.joint_names(o)
            for j in joints[o]:
                a[f"jq/{o}/{j}"] = sim.joint_qpos(o, j)
                a[f"jv/{o}/{j}"] = sim.joint_qvel(o, j)
                limits[f"{o}/{j}"] = sim.joint_limits(o, j).tolist()
                try:
                    a[f"handle/{o}/{j}"] = sim.handle_pos(o, j)
                    handles.append(f"{o}/{j}")
                except Exception:  # noqa: BLE001 - joint without a handle link
                    pass
            lay = sim.layout.objects[o]
            sites[o] = list(lay.site_ids)
            for k in lay.site_ids:
                a[f"site/{o}/{k}"] = sim.site_pos(o, k)
            if lay.activation is not None:
                a[f"act/{o}"] = sim.activated(o)
                functional.append(o)
        meta = {
            "num_envs": sim.num_envs, "dt": sim.dt, "fingers": tuple(sim.fingers), "objects": tuple(sim.object_names),
            "joints": joints, "limits": limits, "handles": handles, "sites": sites, "functional": functional,
            "joint_limits": sim.robot_joint_limits, "groups": {k: [int(i) for i in v] for k, v in sim.layout.groups.items()},
        }
        return cls(a, meta)


class EnvView:
    """The ``env`` argument of generated functions (see :data:`ENV_API`).

    ``source``: a live :class:`~dexforge.sim.BatchSim` or a :class:`StateSnapshot`. Start-of-episode values
    come from :meth:`mark_start` (call it with the worlds that (re)started); without a call, the first
    state seen is the start.
    """

    device = "cpu"

    def __init__(self, source, *, target_pos: np.ndarray | None = None, target_quat: np.ndarray | None = None):
        self._src = source
        self._snap = source if isinstance(source, StateSnapshot) else None
        self._start: StateSnapshot | None = None
        self._target_pos = None if target_pos is None else np.asarray(target_pos, dtype=float)  # [N, 3]
        self._target_quat = None if target_quat is None else np.asarray(target_quat, dtype=float)  # [N, 4]
        self._memo: dict[str, Any] = {}
        self._streaks: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        """key -> (episode_step seen [N], count before that step [N], count at that step [N])."""

    # -------------------------------------------------------------------------------- bookkeeping
    def set_source(self, source) -> None:
        """Point the view at another snapshot (validation) or sim."""
        self._src = source
        self._snap = source if isinstance(source, StateSnapshot) else None
        self._memo.clear()

    def refresh(self) -> None:
        """Forget tensors converted this step (call after every sim step)."""
        self._memo.clear()

    def mark_start(self, ids=None, snapshot: StateSnapshot | None = None) -> None:
        """Record the current state as the episode start of worlds ``ids`` (None = all)."""
        snap = snapshot if snapshot is not None else self._capture()
        if self._start is None or ids is None:
            self._start = StateSnapshot({k: v.copy() for k, v in snap.arrays.items()}, snap.meta)
            return
        ids = np.asarray(ids).reshape(-1)
        for k, v in snap.arrays.items():
            if k in self._start.arrays and np.ndim(v) >= 1 and len(v) == self.num_envs:
                self._start.arrays[k][ids] = v[ids]

    def set_target(self, pos: np.ndarray | None, quat: np.ndarray | None, ids=None) -> None:
        """Set the stage's target palm pose for worlds ``ids`` (None = all) — [n, 3] and [n, 4]."""
        if pos is None:
            self._target_pos = self._target_quat = None
            return
        n = self.num_envs
        if self._target_pos is None:
            self._target_pos = np.zeros((n, 3))
            self._target_quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        sel = slice(None) if ids is None else np.asarray(ids).reshape(-1)
        self._target_pos[sel] = pos
        self._target_quat[sel] = quat

    def streak(self, key: str, cond):
        """Consecutive control steps [N] (int64 tensor) the bool condition ``cond`` [N] has held up to this
        step in each world's current episode. Keyed by ``episode_step``: a repeated call in the same step
        recomputes that step's count; a step that does not follow the last one seen (a new episode, a jump)
        restarts the count."""
        import torch

        c = np.asarray(cond.detach().cpu().numpy() if hasattr(cond, "detach") else cond, dtype=bool).reshape(-1)
        step = np.asarray(self.episode_step.numpy() if hasattr(self.episode_step, "numpy") else self.episode_step,
                          dtype=np.int64).reshape(-1)
        n = len(c)
        seen, before, now = self._streaks.get(key, (np.full(n, -10), np.zeros(n, np.int64), np.zeros(n, np.int64)))
        if len(seen) != n:
            seen, before, now = np.full(n, -10), np.zeros(n, np.int64), np.zeros(n, np.int64)
        same = step == seen
        nxt = step == seen + 1
        base = np.where(same, before, np.where(nxt, now, 0))
        out = np.where(c, base + 1, 0).astype(np.int64)
        self._streaks[key] = (step.copy(), base, out)
        return torch.from_numpy(out.copy())

    def _capture(self) -> StateSnapshot:
        return self._snap if self._snap is not None else StateSnapshot.capture(self._src)

    def _get(self, key: str, live):
        v = self._memo.get(key)
        if v is None:
            raw = self._snap.arrays[key] if self._snap is not None else live()
            v = _t(raw)
            self._memo[key] = v
        return v

    def _start_arr(self, key: str):
        if self._start is None:
            self.mark_start()
        return _t(self._start.arrays[key])

    # ------------------------------------------------------------------------------------ meta
    @property
    def num_envs(self) -> int:
        return int(self._snap.meta["num_envs"] if self._snap is not None else self._src.num_envs)

    @property
    def dt(self) -> float:
        return float(self._snap.meta["dt"] if self._snap is not None else self._src.dt)

    @property
    def fingers(self) -> tuple[str, ...]:
        return tuple(self._snap.meta["fingers"] if self._snap is not None else self._src.fingers)

    @property
    def object_names(self) -> tuple[str, ...]:
        return tuple(self._snap.meta["objects"] if self._snap is not None else self._src.object_names)

    @property
    def joint_groups(self) -> dict[str, list[int]]:
        if self._snap is not None:
            return dict(self._snap.meta["groups"])
        return {k: [int(i) for i in v] for k, v in self._src.layout.groups.items()}

    @property
    def robot_joint_limits(self):
        return _t(self._snap.meta["joint_limits"] if self._snap is not None else self._src.robot_joint_limits)

    # ----------------------------------------------------------------------------------- robot
    @property
    def episode_step(self):
        return self._get("episode_step", lambda: self._src.episode_step.copy())

    @property
    def robot_qpos(self):
        return self._get("robot_qpos", lambda: self._src.robot_qpos)

    @property
    def robot_qvel(self):
        return self._get("robot_qvel", lambda: self._src.robot_qvel)

    @property
    def robot_qpos_target(self):
        return self._get("robot_qpos_target", lambda: self._src.robot_qpos_target)

    @property
    def fingertip_pos(self):
        return self._get("fingertip_pos", lambda: np.array(self._src.fingertip_pos))

    @property
    def palm_pose(self):
        return self._get("palm_pose", lambda: np.array(self._src.palm_pose))

    @property
    def palm_pos(self):
        return self.palm_pose[:, :3]

    @property
    def palm_quat(self):
        return self.palm_pose[:, 3:]

    # ---------------------------------------------------------------------------------- objects
    def _check_obj(self, name: str) -> None:
        if name not in self.object_names:
            raise KeyError(f"no object '{name}' in the scene (objects: {', '.join(self.object_names) or 'none'})")

    def object_pose(self, name: str):
        self._check_obj(name)
        return self._get(f"pose/{name}", lambda: np.array(self._src.object_pose(name)))

    def object_pos(self, name: str):
        return self.object_pose(name)[:, :3]

    def object_quat(self, name: str):
        return self.object_pose(name)[:, 3:]

    def object_linvel(self, name: str):
        self._check_obj(name)
        return self._get(f"linvel/{name}", lambda: self._src.object_linvel(name))

    def object_angvel(self, name: str):
        self._check_obj(name)
        return self._get(f"angvel/{name}", lambda: self._src.object_angvel(name))

    def joint_names(self, name: str) -> tuple[str, ...]:
        self._check_obj(name)
        return tuple(self._snap.meta["joints"][name] if self._snap is not None else self._src.joint_names(name))

    def _check_joint(self, name: str, joint: str) -> None:
        if joint not in self.joint_names(name):
            raise KeyError(f"object '{name}' has no joint '{joint}' (joints: {', '.join(self.joint_names(name)) or 'none'})")

    def joint_qpos(self, name: str, joint: str):
        self._check_joint(name, joint)
        return self._get(f"jq/{name}/{joint}", lambda: self._src.joint_qpos(name, joint))

    def joint_qvel(self, name: str, joint: str):
        self._check_joint(name, joint)
        return self._get(f"jv/{name}/{joint}", lambda: self._src.joint_qvel(name, joint))

    def joint_limits(self, name: str, joint: str):
        self._check_joint(name, joint)
        if self._snap is not None:
            return _t(np.asarray(self._snap.meta["limits"][f"{name}/{joint}"], dtype=float))
        return _t(self._src.joint_limits(name, joint))

    def handle_pos(self, name: str, joint: str | None = None):
        self._check_obj(name)
        if self._snap is not None:
            keys = [h for h in self._snap.meta["handles"] if h.startswith(name + "/")]
            key = f"{name}/{joint}" if joint is not None else (keys[0] if keys else None)
            if key is None or key not in keys:
                raise KeyError(f"object '{name}' has no handle link")
            return _t(self._snap.arrays[f"handle/{key}"])
        return self._get(f"handle/{name}/{joint}", lambda: self._src.handle_pos(name, joint))

    def site_pos(self, name: str, key: str):
        self._check_obj(name)
        return self._get(f"site/{name}/{key}", lambda: self._src.site_pos(name, key))

    def activated(self, name: str):
        self._check_obj(name)
        return self._get(f"act/{name}", lambda: self._src.activated(name))

    def contact_forces(self, name: str):
        self._check_obj(name)
        return self._get(f"cf/{name}", lambda: self._src.contact_forces(name))

    def penetration(self, name: str | None = None):
        if name is None:
            return self._get("penetration", lambda: self._src.penetration())
        self._check_obj(name)
        return self._get(f"pen/{name}", lambda: self._src.penetration(name))

    # ------------------------------------------------------------------------------ episode caches
    def start_object_pos(self, name: str):
        self._check_obj(name)
        return self._start_arr(f"pose/{name}")[:, :3]

    def start_object_quat(self, name: str):
        self._check_obj(name)
        return self._start_arr(f"pose/{name}")[:, 3:]

    def start_joint_qpos(self, name: str, joint: str):
        self._check_joint(name, joint)
        return self._start_arr(f"jq/{name}/{joint}")

    @property
    def start_palm_pos(self):
        return self._start_arr("palm_pose")[:, :3]

    @property
    def start_robot_qpos(self):
        return self._start_arr("robot_qpos")

    # ------------------------------------------------------------------------------------ target
    @property
    def has_target(self) -> bool:
        return self._target_pos is not None

    @property
    def target_pos(self):
        if self._target_pos is None:
            raise AttributeError("this stage has no target pose (check env.has_target)")
        return _t(self._target_pos)

    @property
    def target_quat(self):
        if self._target_quat is None:
            raise AttributeError("this stage has no target pose (check env.has_target)")
        return _t(self._target_quat)
