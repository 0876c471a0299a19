"""``BatchSim``: N worlds of one scene stepped in MuJoCo's C thread pool (``mujoco.batch.Batch``).

The worlds' state lives in one [N, nstate] array owned by the batch; a control step writes joint targets
into its ctrl columns and advances every world ``frame_skip`` physics steps in C threads, after which the
position/velocity stage is recomputed at the new state (so site and body poses are current, at no extra
cost in a persistent batch). State is read back by vectorised gathers; no Python loop touches a world on
the hot path. Results are bit-identical for a given seed and any thread count.
"""

from __future__ import annotations

import os
from typing import Any

import mujoco
import mujoco.batch
import numpy as np

from dexforge.assets.robots.base import CONTACT_GROUPS
from dexforge.errors import ConfigError
from dexforge.scene.config import RandomizationConfig
from dexforge.sim.control import ControlSpec, action_to_targets, free_joints
from dexforge.sim.instrument import instrument
from dexforge.sim.layout import (
    SimLayout,
    adroit_door_layout,
    adroit_door_path,
    layout_from_built,
)
from dexforge.sim.queries import StateQueries
from dexforge.sim.randomize import Randomizer

_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)
_NONE = int(mujoco.mjtStage.mjSTAGE_NONE)
_ACC = int(mujoco.mjtStage.mjSTAGE_ACC)

FREEZE_ARMATURE = 10.0
"""Armature (kg m^2 or kg) added to frozen joints' DoFs while frozen."""


def default_threads() -> int:
    """Worker threads: ``DEXFORGE_SIM_THREADS`` if set, else the number of CPUs."""
    env = os.environ.get("DEXFORGE_SIM_THREADS")
    return int(env) if env else (os.cpu_count() or 1)


def default_backend() -> str:
    """Simulation backend: ``DEXFORGE_SIM_BACKEND`` if set (``--sim-backend`` sets it), else ``cpu``."""
    return os.environ.get("DEXFORGE_SIM_BACKEND") or "cpu"


class BatchSim(StateQueries):
    """N parallel worlds of one scene. Arrays are ``[num_envs, ...]`` numpy; see ``docs/env_api.md``.

    Build with :meth:`from_scene` (a scene config, YAML path or built scene) or :meth:`adroit_door`, or
    directly from a spec, its compiled model and a :class:`SimLayout`. ``persistent=True`` keeps one MjData
    per world (the recomputed position stage then costs nothing); False shares one MjData per thread
    (less memory, the position stage is recomputed after each control step). ``backend="warp"`` steps the
    worlds with MuJoCo Warp on ``device`` (``warp_options``: ``nconmax``, ``njmax``); see ``docs/sim_warp.md``.
    """

    def __init__(
        self,
        spec: mujoco.MjSpec,
        model: mujoco.MjModel,
        layout: SimLayout,
        num_envs: int,
        *,
        frame_skip: int,
        seed: int = 0,
        nthread: int | None = None,
        control: ControlSpec | None = None,
        randomization: RandomizationConfig | None = None,
        scene: Any = None,
        persistent: bool = True,
        backend: str | None = None,
        device: str | None = None,
        warp_options: dict | None = None,
    ):
        if num_envs < 1:
            raise ConfigError("must be >= 1", "num_envs")
        if frame_skip < 1:
            raise ConfigError("must be >= 1", "frame_skip")
        self.layout = layout
        self.scene = scene
        """The :class:`~dexforge.scene.builder.BuiltScene` this batch was built from, or None."""
        self.num_envs = int(num_envs)
        self.frame_skip = int(frame_skip)
        self.model, self.sensors = instrument(spec, model, layout)
        self.nthread = int(nthread if nthread is not None else default_threads())
        self.backend = backend = backend or default_backend()
        """``cpu`` (MuJoCo's C threads) or ``warp`` (MuJoCo Warp on ``device``; ``sim/warp_backend.py``)."""
        if backend == "warp":
            from dexforge.sim.warp_backend import WarpBatch

            self.batch = WarpBatch(self.model, self.num_envs, device=device, **(warp_options or {}))
        elif backend == "cpu":
            self.batch = mujoco.batch.Batch(self.model, self.num_envs, nthread=self.nthread, persistent=persistent)
        else:
            raise ConfigError(f"unknown simulation backend '{backend}' (cpu, warp)", "sim_backend")
        b = self.batch
        # state views (writes are the worlds' state at their next call)
        self._qpos = b.bind("qpos")  # [N, nq]
        self._qvel = b.bind("qvel")  # [N, nv]
        self._ctrl = b.bind("ctrl")  # [N, nu]
        self._time = b.bind("time")  # [N]
        self._eq_active = b.bind("eq_active") if self.model.neq else None  # [N, neq]
        # outputs, refreshed by every call
        self._site_xpos = b.bind("site_xpos")  # [N, nsite, 3]
        self._site_xmat = b.bind("site_xmat")  # [N, nsite, 9]
        self._xpos = b.bind("xpos")  # [N, nbody, 3]
        self._xquat = b.bind("xquat")  # [N, nbody, 4]
        self._sensordata = b.bind("sensordata")  # [N, nsensordata]
        self._eq_data = b.expand("eq_data") if len(self.sensors.eq_ids) else None  # [N, neq, 11]
        self._armature = b.expand("dof_armature") if len(self.sensors.eq_ids) else None  # [N, nv]

        self._act = layout.actuator_ids
        self._group_onehot = np.zeros((len(CONTACT_GROUPS), len(self.sensors.force_group)))  # [6, K]
        self._group_onehot[self.sensors.force_group, np.arange(len(self.sensors.force_group))] = 1.0
        self._act_slice = _as_slice(self._act)
        self._qadr_slice = _as_slice(layout.qpos_adr)
        self._dadr_slice = _as_slice(layout.dof_adr)
        lo = self.model.actuator_ctrlrange[self._act, 0]
        hi = self.model.actuator_ctrlrange[self._act, 1]
        limited = self.model.actuator_ctrllimited[self._act].astype(bool)
        self._ctrl_lo = np.where(limited, lo, -np.inf)
        self._ctrl_hi = np.where(limited, hi, np.inf)
        self.targets = np.zeros((self.num_envs, layout.num_joints))  # [N, J] joint position targets
        self.control = control or ControlSpec()
        self._free = free_joints(layout, self.control.mode)
        self._frozen = np.zeros(layout.num_joints, dtype=bool)
        self.randomization = randomization or RandomizationConfig()
        self._randomizer = Randomizer(b, self.model, layout, self.randomization)
        self._rngs = _world_rngs(seed, self.num_envs)
        self.episode_step = np.zeros(self.num_envs, dtype=np.int64)  # [N] control steps since reset
        self._ik = None
        self._cache: dict[str, np.ndarray] = {}
        self._torch = None
        self.reset()
        self.set_control_mode(self.control.mode)

    # ------------------------------------------------------------------------------------ construction

    @classmethod
    def from_scene(cls, scene, num_envs: int, **kwargs) -> BatchSim:
        """From a :class:`SceneConfig`, a scene YAML path, or a built scene; rates and randomization from it."""
        from dexforge.scene.builder import BuiltScene, build_scene
        from dexforge.scene.config import SceneConfig

        if isinstance(scene, str | os.PathLike):
            from dexforge.scene.io import load_scene

            scene = load_scene(scene)
        built = scene if isinstance(scene, BuiltScene) else build_scene(scene)
        if not isinstance(built.config, SceneConfig):  # pragma: no cover - builder invariant
            raise ConfigError("built scene has no SceneConfig")
        kwargs.setdefault("frame_skip", built.frame_skip)
        kwargs.setdefault("randomization", built.config.randomization)
        return cls(built.spec, built.model, layout_from_built(built), num_envs, scene=built, **kwargs)

    @classmethod
    def adroit_door(cls, num_envs: int, **kwargs) -> BatchSim:
        """gymnasium-robotics' Adroit door model at its own timestep and frame skip 5 (benchmarks, checks)."""
        spec = mujoco.MjSpec.from_file(adroit_door_path())
        model = spec.compile()
        kwargs.setdefault("frame_skip", 5)
        return cls(spec, model, adroit_door_layout(model), num_envs, **kwargs)

    @property
    def device(self) -> str:
        """Where the worlds are stepped: ``cpu-threads`` or ``warp:<device>`` (``warp:cpu``, ``warp:cuda:0``)."""
        return f"warp:{self.batch.device}" if self.backend == "warp" else "cpu-threads"

    # ------------------------------------------------------------------------------------------ control

    @property
    def free_joint_ids(self) -> np.ndarray:
        """Indices into the J robot joints that actions drive (the control mode's free joints)."""
        return self._free

    @property
    def action_dim(self) -> int:
        """Size of one world's action: free joints, or 6 + free non-arm joints in ``ee_delta`` mode."""
        if self.control.action_type == "ee_delta":
            return 6 + len(self._ee_hand_joints())
        return len(self._free)

    @property
    def control_dt(self) -> float:
        """Seconds per control step (``frame_skip * timestep``)."""
        return self.frame_skip * float(self.model.opt.timestep)

    def set_control_mode(self, mode: str, action_type: str | None = None) -> None:
        """Switch control mode: joints outside the mode freeze at their current value in every world."""
        free = free_joints(self.layout, mode)
        action_type = action_type or self.control.action_type
        if action_type not in ("delta", "absolute", "ee_delta"):
            raise ConfigError(f"unknown action type '{action_type}' (delta, absolute, ee_delta)", "action_type")
        if action_type == "ee_delta" and len(self.layout.groups.get("arm", [])) == 0:
            raise ConfigError("ee_delta control needs a robot with an 'arm' joint group", "action_type")
        self._free = free
        self.control = ControlSpec(mode=mode, action_type=action_type, delta_scale=self.control.delta_scale)  # type: ignore[arg-type]
        frozen = np.ones(self.layout.num_joints, dtype=bool)
        frozen[self._free] = False
        self._frozen = frozen
        self._apply_freeze(np.arange(self.num_envs))

    def refreeze(self, ids=None) -> None:
        """Hold the frozen joints of worlds ``ids`` (None = all; indices or a bool mask) at their current values.

        Call after :meth:`set_state` restored states recorded under another freeze (e.g. a previous stage's
        end states): the frozen joints' targets, equality constraints and armature are re-set from the
        restored positions, so they neither spring back nor drift.
        """
        self._apply_freeze(_normalize_ids(ids, self.num_envs))

    def _apply_freeze(self, ids: np.ndarray, set_const: bool = True) -> None:
        """Hold frozen joints of worlds ``ids`` at their current value: position target, an active joint
        equality at that value, and a large armature (so arm motion cannot swing frozen fingers)."""
        if self._eq_data is None or len(ids) == 0:
            return
        eq = self.sensors.eq_ids
        q = self._qpos[np.ix_(ids, self.layout.qpos_adr)]  # [n, J]
        self.targets[np.ix_(ids, np.flatnonzero(self._frozen))] = q[:, self._frozen]
        self._eq_data[np.ix_(ids, eq, [0])] = q[:, :, None]
        self._eq_active[np.ix_(ids, eq)] = self._frozen[None, :].astype(float)
        dofs = self.layout.dof_adr
        base = self.model.dof_armature[dofs]
        self._armature[np.ix_(ids, dofs)] = base + FREEZE_ARMATURE * self._frozen
        if set_const:  # outside reset: recompute constants and stages so the next step sees the equalities
            sel = None if len(ids) == self.num_envs else ids.astype(np.int32)
            self.batch.set_const(sel)
            self.batch.forward(sel, stage=_VEL)
            self._cache.clear()
        self._write_ctrl()

    def set_joint_targets(self, targets: np.ndarray) -> None:
        """Absolute joint targets [N, J] (joint units); frozen joints keep theirs; clipped to limits."""
        t = np.asarray(targets, dtype=float).reshape(self.num_envs, self.layout.num_joints)
        free = ~self._frozen
        rng = self.layout.joint_range
        self.targets[:, free] = np.clip(t[:, free], rng[free, 0], rng[free, 1])

    def apply_action(self, action) -> None:
        """Map normalised actions [N, action_dim] in [-1, 1] to joint targets (see ``ControlSpec``)."""
        a = np.asarray(action, dtype=float)
        if a.shape != (self.num_envs, self.action_dim):
            raise ValueError(f"action must have shape ({self.num_envs}, {self.action_dim}); got {a.shape}")
        if self.control.action_type == "ee_delta":
            self._apply_ee_action(a)
        else:
            self.targets = action_to_targets(a, self.targets, self._free, self.layout.joint_range, self.control)

    def _write_ctrl(self) -> None:
        c = np.clip(self.targets, self._ctrl_lo, self._ctrl_hi)
        self._ctrl[:, self._act_slice] = c

    def step(self, action=None) -> None:
        """One control step: optional action, then ``frame_skip`` physics steps in every world."""
        if action is not None:
            self.apply_action(action)
        self._write_ctrl()
        self.batch.step(nstep=self.frame_skip, stage=_VEL)
        self.episode_step += 1
        self._cache.clear()

    # ------------------------------------------------------------------------------------------- reset

    def reset(self, ids=None, seed: int | list[int] | None = None) -> np.ndarray:
        """Reset worlds ``ids`` (None = all; indices or a bool mask) to the initial state plus randomization.

        ``seed`` re-seeds the per-world generators first (as gymnasium's ``reset(seed=)``): an int seeds
        every world (world i gets the i-th child of the seed sequence); a list of N ints seeds each world.
        Returns the reset world indices.
        """
        if seed is not None:
            self._rngs = _world_rngs(seed, self.num_envs)
        ids = _normalize_ids(ids, self.num_envs)
        if len(ids) == 0:
            return ids
        lay = self.layout
        b = self.batch
        sel = None if len(ids) == self.num_envs else ids.astype(np.int32)
        key = lay.init_key if lay.init_key >= 0 else -1
        b.reset(sel, keyframe=key, stage=_NONE)
        qpos = np.broadcast_to(lay.init_qpos, (len(ids), self.model.nq)).copy()  # [n, nq]
        changed = self._randomizer.apply(ids, self._rngs, qpos)
        self._qpos[ids] = qpos
        self._qvel[ids] = 0.0
        self.targets[ids] = np.clip(qpos[:, lay.qpos_adr], lay.joint_range[:, 0], lay.joint_range[:, 1])
        ctrl = np.broadcast_to(lay.init_ctrl, (len(ids), self.model.nu)).copy()
        ctrl[:, self._act] = np.clip(self.targets[ids], self._ctrl_lo, self._ctrl_hi)
        self._ctrl[ids] = ctrl
        if self._eq_active is not None:
            self._eq_active[ids] = 0.0
        if self._eq_data is not None and self._frozen.any():
            self._apply_freeze(ids, set_const=False)
            changed = True
        if changed:
            b.set_const(sel)
        b.forward(sel, stage=_ACC)
        self.episode_step[ids] = 0
        self._cache.clear()
        return ids

    # ------------------------------------------------------------------------------- raw state (copies)

    def get_state(self) -> np.ndarray:
        """Copy of every world's full integration state [N, nstate] (mjSTATE_INTEGRATION)."""
        return self.batch.state.copy()

    def set_state(self, state: np.ndarray, ids=None) -> None:
        """Restore states [n, nstate] from :meth:`get_state` into worlds ``ids`` and recompute derived data."""
        ids = _normalize_ids(ids, self.num_envs)
        self.batch.state[ids] = state
        self.targets[ids] = self._ctrl[np.ix_(ids, self._act)]
        self.batch.forward(None if len(ids) == self.num_envs else ids, stage=_ACC)
        self._cache.clear()

    # ------------------------------------------------------------------------------------------- torch

    @property
    def torch(self):
        """The same state API returning zero-copy ``torch`` tensors (``sim.torch.fingertip_pos``)."""
        if self._torch is None:
            from dexforge.sim.torch_view import TorchView

            self._torch = TorchView(self)
        return self._torch

    # --------------------------------------------------------------------------------------------- IK

    def _ee_hand_joints(self) -> np.ndarray:
        arm = set(self.layout.groups.get("arm", np.zeros(0, np.int64)).tolist())
        return np.asarray([j for j in self._free if j not in arm], dtype=np.int64)

    def _apply_ee_action(self, a: np.ndarray) -> None:
        from dexforge.control.ik import DeltaPoseIK

        if self._ik is None:
            self._ik = DeltaPoseIK(self.model, self.layout)
        arm = self.layout.groups["arm"]
        hand = self._ee_hand_joints()
        pose = self.ee_pose
        sol = self._ik.solve_delta(self._qpos.copy(), pose, a[:, :3] * self._ik.pos_scale, a[:, 3:6] * self._ik.rot_scale)
        rng = self.layout.joint_range
        arm_list = [int(j) for j in arm]
        free_arm = np.asarray([j for j in arm_list if not self._frozen[j]], dtype=np.int64)
        pos_in_arm = np.asarray([arm_list.index(int(j)) for j in free_arm], dtype=np.int64)
        self.targets[:, free_arm] = np.clip(sol[:, pos_in_arm], rng[free_arm, 0], rng[free_arm, 1])
        if len(hand):
            t = self.targets[:, hand] + np.clip(a[:, 6:], -1, 1) * self.control.delta_scale
            self.targets[:, hand] = np.clip(t, rng[hand, 0], rng[hand, 1])

    # ------------------------------------------------------------------------------------------ helpers

    def world_data(self, i: int) -> mujoco.MjData:
        """A standalone MjData of world ``i`` (forward done), e.g. to render it; not a view."""
        d = self.batch.get_data(i)
        mujoco.mj_forward(self.batch.get_model(i), d)
        return d

    def close(self) -> None:
        self._cache.clear()


def _as_slice(ix: np.ndarray):
    ix = np.asarray(ix)
    if len(ix) and np.array_equal(ix, np.arange(ix[0], ix[0] + len(ix))):
        return slice(int(ix[0]), int(ix[0]) + len(ix))
    return ix


def _world_rngs(seed, n: int) -> list[np.random.Generator]:
    """One generator per world: children of ``SeedSequence(seed)``, or ``default_rng(seed[i])`` for a list."""
    if isinstance(seed, int | np.integer):
        return [np.random.default_rng(s) for s in np.random.SeedSequence(int(seed)).spawn(n)]
    seeds = [int(s) for s in seed]
    if len(seeds) != n:
        raise ValueError(f"need one seed per world ({n}); got {len(seeds)}")
    return [np.random.default_rng(s) for s in seeds]


def _normalize_ids(ids, n: int) -> np.ndarray:
    if ids is None:
        return np.arange(n, dtype=np.int64)
    a = np.asarray(ids)
    if a.dtype == bool:
        if a.shape != (n,):
            raise ValueError(f"a boolean world mask must have shape ({n},)")
        return np.flatnonzero(a).astype(np.int64)
    a = np.unique(a.astype(np.int64).ravel())
    if len(a) and (a[0] < 0 or a[-1] >= n):
        raise ValueError(f"world ids must be in [0, {n})")
    return a
