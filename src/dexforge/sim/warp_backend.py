"""MuJoCo Warp backend of :class:`~dexforge.sim.batch.BatchSim` (``BatchSim(..., backend="warp")``).

:class:`WarpBatch` gives mujoco-warp's batched ``Model``/``Data`` (``put_model``, ``make_data(nworld=N)``,
``step``) the interface of ``mujoco.batch.Batch`` that ``BatchSim`` drives -- ``state``, ``bind``,
``expand``, ``step``, ``forward``, ``reset``, ``set_const``, ``get_model``, ``get_data`` -- so everything
above it (control modes and DoF freezing, per-world randomization, the state/contact API that generated
code reads, the torch view) runs unchanged on either backend.

Host mirrors. The worlds live on the Warp device in float32 (Warp's precision); BatchSim reads and writes
float64 numpy arrays in the C batch's layout: ``state`` is ``[N, nstate]`` in ``mjSTATE_INTEGRATION``
order, the bound state fields (qpos, qvel, ctrl, time, eq_active, ...) are views of it, and the bound
outputs (site_xpos, xpos, xquat, sensordata, ...) are read-only arrays refreshed by every call:

* ``step``: uploads ctrl (the only state a control step writes), runs ``mujoco_warp.step`` ``nstep``
  times, recomputes the position and velocity stages at the new state (the C batch's ``stage=mjSTAGE_VEL``:
  poses and position/velocity sensors current, contact sensors from the last substep), then downloads
  the state and the bound outputs;
* ``reset``: on the host (defaults or a keyframe, as ``mj_resetData``); the next call uploads it;
* ``forward`` / ``set_const``: upload the whole state and every expanded model field, run on every
  world (both are pure functions of the state), and refresh the outputs of the worlds asked for only.

Per-world model fields (``expand``) are Warp's batched model arrays (leading dimension N); the constants
``set_const`` derives from them are batched with them. Features Warp lacks raise
:class:`WarpUnsupportedError` naming the feature; a contact or constraint buffer overflow raises
:class:`WarpCapacityError` instead of dropping contacts, and a non-finite state raises
:class:`WarpSimulationError` naming the worlds.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from typing import Any

import mujoco
import numpy as np

from dexforge.errors import ConfigError, DexforgeError, require

_INTEGRATION = int(mujoco.mjtState.mjSTATE_INTEGRATION)
_NONE = int(mujoco.mjtStage.mjSTAGE_NONE)
_POS = int(mujoco.mjtStage.mjSTAGE_POS)
_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)

STATE_FIELDS: dict[int, str] = {
    int(mujoco.mjtState.mjSTATE_TIME): "time",
    int(mujoco.mjtState.mjSTATE_QPOS): "qpos",
    int(mujoco.mjtState.mjSTATE_QVEL): "qvel",
    int(mujoco.mjtState.mjSTATE_ACT): "act",
    int(mujoco.mjtState.mjSTATE_HISTORY): "history",
    int(mujoco.mjtState.mjSTATE_WARMSTART): "qacc_warmstart",
    int(mujoco.mjtState.mjSTATE_CTRL): "ctrl",
    int(mujoco.mjtState.mjSTATE_QFRC_APPLIED): "qfrc_applied",
    int(mujoco.mjtState.mjSTATE_XFRC_APPLIED): "xfrc_applied",
    int(mujoco.mjtState.mjSTATE_EQ_ACTIVE): "eq_active",
    int(mujoco.mjtState.mjSTATE_MOCAP_POS): "mocap_pos",
    int(mujoco.mjtState.mjSTATE_MOCAP_QUAT): "mocap_quat",
    int(mujoco.mjtState.mjSTATE_USERDATA): "userdata",
    int(mujoco.mjtState.mjSTATE_PLASTIC): "plastic",
}
"""mjtState component -> the Warp ``Data`` field holding it (mjSTATE_PLUGIN has none: plugins are refused)."""

STEP_DOWNLOAD = ("time", "qpos", "qvel", "act", "history", "qacc_warmstart", "plastic")
"""State components a physics step changes (downloaded after ``step``; the rest only change on the host)."""

SETCONST_OUTPUTS = (
    "body_subtreemass", "body_invweight0", "dof_invweight0", "tendon_invweight0", "tendon_length0",
    "actuator_acc0", "geom_aabb", "geom_rbound", "eq_data", "cam_pos0", "cam_poscom0", "cam_mat0",
    "light_pos0", "light_poscom0", "light_dir0",
)
"""Model fields ``mujoco_warp.set_const`` writes; batched as soon as any field is, so each world keeps its own."""

CAPACITY_FLAGS = ("NEFC", "NJMAX_NNZ", "BROADPHASE", "NARROWPHASE", "CCD", "HFIELD", "CONTACT_MATCH", "NVMAX",
                  "EPA_HORIZON")
"""``mujoco_warp.OverflowType`` bits that mean dropped contacts/constraints (solver iteration limits are not
errors, as in C)."""


class WarpUnsupportedError(ConfigError):
    """The scene or the request uses a feature MuJoCo Warp does not support; ``feature`` names it."""

    def __init__(self, feature: str, detail: str = ""):
        self.feature = feature
        msg = f"MuJoCo Warp does not support {feature}" + (f" ({detail})" if detail else "")
        super().__init__(msg + "; use the C backend (--sim-backend cpu) for this scene", "sim_backend")


class WarpCapacityError(DexforgeError, RuntimeError):
    """A Warp contact/constraint buffer overflowed in some worlds (contacts would be dropped)."""


class WarpSimulationError(DexforgeError, RuntimeError):
    """Some worlds' state became non-finite (where the C backend reports a simulation error)."""


def _mjw():
    require("warp", "warp")
    return require("mujoco_warp", "warp")


def check_supported(model: mujoco.MjModel) -> None:
    """Raise :class:`WarpUnsupportedError` for what this backend refuses beyond ``put_model``'s own checks."""
    if model.nplugin or (model.body_plugin != -1).any() or (model.sensor_plugin != -1).any():
        raise WarpUnsupportedError("engine plugins", f"{model.nplugin} plugin instance(s)")
    if model.opt.solver == int(mujoco.mjtSolver.mjSOL_PGS):
        raise WarpUnsupportedError("the PGS solver (opt.solver)", "Warp has Newton and CG")
    if model.opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_SLEEP):
        raise WarpUnsupportedError("body sleeping (mjENBL_SLEEP) with host-side state", "sleep state is not in mjState")


def default_capacity(model: mujoco.MjModel, nconmax: int | None, njmax: int | None) -> tuple[int, int]:
    """Contact / constraint rows per world: ``nconmax`` = max(64, mujoco-warp's guess); ``njmax`` = an upper
    bound for that many contacts: every equality (6 rows) and joint limit plus each contact's rows
    (pyramidal cone ``2 (condim - 1)``, elliptic ``condim``) at the model's largest condim."""
    if nconmax is None:
        nconmax = 64
    if njmax is None:
        condim = int(model.geom_condim.max()) if model.ngeom else 3
        rows = 2 * (condim - 1) if model.opt.cone == int(mujoco.mjtCone.mjCONE_PYRAMIDAL) else condim
        rows = max(rows, 1)
        njmax = 6 * model.neq + int(model.jnt_limited.sum()) + int(nconmax) * rows
    return int(nconmax), int(njmax)


class WarpBatch:
    """``nsim`` worlds of ``model`` on a Warp device, with ``mujoco.batch.Batch``'s interface (see module doc).

    ``device``: a Warp device (``"cpu"``, ``"cuda:0"``); None = Warp's preferred one. ``nconmax`` / ``njmax``:
    contact and constraint capacity per world (mujoco-warp's defaults when None).
    """

    def __init__(self, model: mujoco.MjModel, nsim: int, *, device: str | None = None,
                 nconmax: int | None = None, njmax: int | None = None):
        mjw = _mjw()
        import warp as wp

        self._wp, self._mjw = wp, mjw
        if wp.config.log_level == wp.LOG_INFO:  # per-module load lines: keep stdout/stderr readable
            wp.config.log_level = wp.LOG_WARNING
        wp.init()
        try:
            self.device = str(wp.get_device(device))
        except (RuntimeError, ValueError) as exc:
            have = ", ".join(str(d) for d in wp.get_devices())
            raise ConfigError(f"no Warp device '{device}' on this machine (devices: {have})", "device") from exc
        self.model = model
        self.nsim = int(nsim)
        check_supported(model)
        nconmax, njmax = default_capacity(model, nconmax, njmax)
        self.nconmax, self.njmax = nconmax, njmax
        with wp.ScopedDevice(self.device):
            try:
                self.m = mjw.put_model(model)
                self.d = mjw.make_data(model, nworld=self.nsim, nconmax=nconmax, njmax=njmax)
            except NotImplementedError as exc:
                raise WarpUnsupportedError("a feature of this model", str(exc)) from exc
            except ValueError as exc:
                raise WarpUnsupportedError("this model's options", str(exc)) from exc
        self._batchable = {f.name for f in dataclasses.fields(type(self.m))
                           if tuple(getattr(f.type, "shape", ()) or ())[:1] == ("*",)}
        self._components: list[tuple[str, int, int]] = []  # (Data field, offset, size) in mjSTATE_INTEGRATION
        off = 0
        for bit in range(int(mujoco.mjtState.mjNSTATE)):
            c = 1 << bit
            if not _INTEGRATION & c:
                continue
            size = int(mujoco.mj_stateSize(model, c))
            if size and c not in STATE_FIELDS:
                raise WarpUnsupportedError(f"state component {mujoco.mjtState(c).name}")
            if size:
                self._components.append((STATE_FIELDS[c], off, size))
            off += size
        self.nstate = off
        self.state = np.zeros((self.nsim, self.nstate))  # [N, nstate] host mirror, mjSTATE_INTEGRATION
        self._data0 = mujoco.MjData(model)
        self._bound: dict[str, np.ndarray] = {}
        self._expanded: dict[str, np.ndarray] = {}
        self.reset()
        self._upload_state()

    # ------------------------------------------------------------------------------------- host views

    def _component(self, name: str) -> tuple[int, int]:
        for field, off, size in self._components:
            if field == name:
                return off, size
        return 0, 0

    def bind(self, name: str) -> np.ndarray:
        """A live ``[nsim, ...]`` float64 array over a Data field: state fields are views of ``state``
        (writable; uploaded at the next call), other fields are read-only outputs refreshed by every call."""
        if name in self._bound:
            return self._bound[name]
        template = np.zeros(1) if name == "time" else getattr(self._data0, name, None)
        if not isinstance(template, np.ndarray):
            raise ValueError(f"'{name}' is not an MjData array field")
        if name in STATE_FIELDS.values():
            off, size = self._component(name)
            view = self.state[:, off : off + size]
            out = view[:, 0] if name == "time" else view.reshape(self.nsim, *template.shape)
        else:
            if getattr(self.d, name, None) is None:
                raise WarpUnsupportedError(f"the Data field '{name}'")
            out = np.zeros((self.nsim, *template.shape))
            out[:] = self._device_numpy(getattr(self.d, name)).reshape(out.shape)
            out.flags.writeable = False
        self._bound[name] = out
        return out

    def expand(self, name: str) -> np.ndarray:
        """Per-world values of model field ``name`` ``[nsim, ...]`` (float64 host copy; uploaded at the next
        reset/forward/set_const, as BatchSim always runs one of those after writing them)."""
        if name in self._expanded:
            return self._expanded[name]
        template = getattr(self.model, name, None)
        if name not in self._batchable or not isinstance(template, np.ndarray):
            raise WarpUnsupportedError(f"a per-world '{name}'", "not a batched mujoco-warp Model field")
        for f in (name, *SETCONST_OUTPUTS):
            self._batch_model_field(f)
        out = np.broadcast_to(template.astype(float), (self.nsim, *template.shape)).copy()
        self._expanded[name] = out
        return out

    def _batch_model_field(self, name: str) -> None:
        arr = getattr(self.m, name, None)
        if arr is None or name not in self._batchable or arr.shape[0] == self.nsim:
            return
        host = np.repeat(self._device_numpy(arr)[:1], self.nsim, axis=0)
        setattr(self.m, name, self._wp.array(host, dtype=arr.dtype, device=self.device))

    # ---------------------------------------------------------------------------------------- transfers

    def _device_numpy(self, arr) -> np.ndarray:
        return arr.numpy()  # a view on the CPU device, a copy from a GPU

    def _upload(self, arr, host: np.ndarray) -> None:
        shape = (arr.shape[0], *arr.shape[1:], *getattr(arr.dtype, "_shape_", ()))
        src = np.ascontiguousarray(host.reshape(shape), dtype=self._np_dtype(arr))
        if self.device == "cpu":
            arr.numpy()[...] = src
        else:
            arr.assign(src)

    def _np_dtype(self, arr):
        return self._wp.dtype_to_numpy(getattr(arr.dtype, "_wp_scalar_type_", arr.dtype))

    def _upload_state(self, fields=None) -> None:
        for field, off, size in self._components:
            if fields is None or field in fields:
                val = self.state[:, off : off + size]
                self._upload(getattr(self.d, field), val != 0 if field == "eq_active" else val)

    def _upload_model(self) -> None:
        for name, host in self._expanded.items():
            self._upload(getattr(self.m, name), host)

    def _download_state(self, fields=STEP_DOWNLOAD) -> None:
        for field, off, size in self._components:
            if field in fields:
                self.state[:, off : off + size] = self._device_numpy(getattr(self.d, field)).reshape(self.nsim, size)

    def _download_outputs(self, ids: np.ndarray | None = None) -> None:
        for name, host in self._bound.items():
            if name in STATE_FIELDS.values():
                continue
            val = self._device_numpy(getattr(self.d, name)).reshape(host.shape)
            host.flags.writeable = True
            if ids is None:
                host[...] = val
            else:
                host[ids] = val[ids]
            host.flags.writeable = False

    def _check_overflow(self) -> None:
        flags = self._device_numpy(self.d.overflow)
        bad = 0
        for k in CAPACITY_FLAGS:
            bad |= int(getattr(self._mjw.OverflowType, k, 0))
        hit = np.flatnonzero(flags & bad)
        if len(hit):
            names = [k for k in CAPACITY_FLAGS if int(flags[hit[0]]) & int(getattr(self._mjw.OverflowType, k, 0))]
            raise WarpCapacityError(
                f"MuJoCo Warp buffer overflow ({', '.join(names)}) in {len(hit)} world(s), e.g. world {hit[0]}: "
                "contacts or constraints were dropped; raise them with BatchSim(..., warp_options={'nconmax': ..., 'njmax': ...})"
            )

    # ------------------------------------------------------------------------------------------- calls

    def step(self, ids=None, nstep: int = 1, stage: int = _NONE) -> None:
        """Advance every world ``nstep`` physics steps, then compute the stages up to ``stage`` at the new state."""
        if ids is not None:
            raise WarpUnsupportedError("stepping a subset of worlds", "Warp steps every world of the batch")
        wp, mjw = self._wp, self._mjw
        self._upload_state(("ctrl",))
        with wp.ScopedDevice(self.device):
            for _ in range(int(nstep)):
                mjw.step(self.m, self.d)
            self._stages(stage)
        self._check_overflow()
        self._download_state()
        bad = np.flatnonzero(~np.isfinite(self.state).all(axis=1))
        if len(bad):
            raise WarpSimulationError(
                f"MuJoCo Warp produced non-finite state in {len(bad)} world(s), e.g. world {bad[0]} (unstable "
                "physics: lower the timestep or the gains); reset those worlds before stepping again"
            )
        self._download_outputs()

    def advance(self, nstep: int) -> float:
        """Benchmark: ``nstep`` physics steps of every world on the device, no host transfer; returns the
        seconds taken. The device state is then restored from the host mirror (nothing visible changes)."""
        wp = self._wp
        wp.synchronize_device(self.device)
        t0 = time.perf_counter()
        with wp.ScopedDevice(self.device):
            for _ in range(int(nstep)):
                self._mjw.step(self.m, self.d)
        wp.synchronize_device(self.device)
        dt = time.perf_counter() - t0
        self._upload_state()
        return dt

    def _stages(self, stage: int) -> None:
        mjw = self._mjw
        if stage >= int(mujoco.mjtStage.mjSTAGE_ACC):
            mjw.forward(self.m, self.d)
            return
        if stage >= _POS:
            mjw.fwd_position(self.m, self.d)
            mjw.sensor_pos(self.m, self.d)
        if stage >= _VEL:
            mjw.fwd_velocity(self.m, self.d)
            mjw.sensor_vel(self.m, self.d)

    def forward(self, ids=None, stage: int = int(mujoco.mjtStage.mjSTAGE_ACC)) -> None:
        """Upload state and model fields, compute the stages up to ``stage``; refresh the outputs of ``ids``."""
        self._upload_state()
        self._upload_model()
        with self._wp.ScopedDevice(self.device):
            self._stages(int(stage))
        self._download_outputs(None if ids is None else np.asarray(ids, dtype=np.int64))

    def set_const(self, ids=None) -> None:
        """``mj_setConst`` per world (``mujoco_warp.set_const``; unchanged worlds recompute the same constants)."""
        self._upload_state()
        self._upload_model()
        with self._wp.ScopedDevice(self.device):
            self._mjw.set_const(self.m, self.d)

    def reset(self, ids=None, keyframe: Any = -1, stage: int = _NONE) -> None:
        """Reset worlds ``ids`` to the model defaults (-1) or a keyframe (one for all, or one per world) on the
        host, as ``mj_resetData`` / ``mj_resetDataKeyframe``; ``stage`` then runs :meth:`forward` on them."""
        rows = np.arange(self.nsim) if ids is None else np.asarray(ids, dtype=np.int64)
        keys = np.broadcast_to(np.asarray(keyframe, dtype=np.int64).ravel(), (len(rows),))  # [n]
        d = self._data0
        for key in np.unique(keys):
            if key >= 0:
                mujoco.mj_resetDataKeyframe(self.model, d, int(key))
            else:
                mujoco.mj_resetData(self.model, d)
            row = np.zeros(self.nstate)  # [nstate]
            mujoco.mj_getState(self.model, d, row, _INTEGRATION)
            self.state[rows[keys == key]] = row
        if stage != _NONE:
            self.forward(rows, stage)

    # ------------------------------------------------------------------------------------- one world

    def get_model(self, sim: int, model: mujoco.MjModel | None = None) -> mujoco.MjModel:
        """A copy of the model with world ``sim``'s per-world fields (constants recomputed by ``mj_setConst``)."""
        m = copy.copy(self.model) if model is None else model
        for name, host in self._expanded.items():
            getattr(m, name)[...] = host[sim]
        if self._expanded:
            mujoco.mj_setConst(m, mujoco.MjData(m))
        return m

    def get_data(self, sim: int, data: mujoco.MjData | None = None) -> mujoco.MjData:
        """World ``sim``'s state in an MjData (derived fields are not computed: run ``mj_forward``)."""
        d = mujoco.MjData(self.model) if data is None else data
        mujoco.mj_setState(self.model, d, self.state[sim], _INTEGRATION)
        return d
