"""Throughput benchmark of the batched simulator (``dexforge bench sim``; ``bench/bench_sim.py``).

Per model and world count N, on the same thread count:

* ``dexforge_sps``: env steps/s through the public batched API (actions in; robot qpos, fingertip poses,
  object pose and per-group contact forces out, every step);
* ``rollout_sps``: raw ``mujoco.rollout`` of the same uninstrumented model, N worlds, the same number of
  physics steps in one call (the physical limit);
* ``gymnasium_sps``: gymnasium-robotics ``AdroitHandDoor-v1`` env steps/s (one env; Door rows only).

Door rows step the Adroit door model at gymnasium's frame skip (5). Each figure is the best of ``reps``
interleaved repetitions, which filters out other processes' bursts on a shared machine.
"""

from __future__ import annotations

import os
import platform
import time
from dataclasses import dataclass

import mujoco
import mujoco.rollout
import numpy as np

MODELS = ("adroit_door", "franka_leap_cube")


@dataclass(frozen=True)
class BenchConfig:
    """What to measure."""

    num_envs: tuple[int, ...] = (1, 16, 64, 256)
    """World counts N."""
    threads: int = 2
    """Threads for both the batched API and raw rollout."""
    models: tuple[str, ...] = MODELS
    """``adroit_door`` and/or ``franka_leap_cube``."""
    worlds_steps: int = 2048
    """Env steps per measurement summed over worlds (T = max(min_steps, worlds_steps // N))."""
    min_steps: int = 10
    """Fewest control steps per measurement."""
    reps: int = 8
    """Interleaved repetitions (short, back to back); the best is reported, the usual filter for
    contention on a shared machine."""
    seed: int = 0


def _make_sim(name: str, n: int, threads: int, **backend):
    """The benchmark model ``name`` with N worlds; ``backend``: BatchSim's ``backend``/``device`` keywords."""
    from dexforge.sim.batch import BatchSim

    if name == "adroit_door":
        return BatchSim.adroit_door(n, nthread=threads, control=_absolute(), **backend)
    from dexforge.scene.config import ObjectConfig, SceneConfig

    cfg = SceneConfig(
        name="bench_franka_leap_cube",
        robot={"name": "franka_leap"},
        objects=[ObjectConfig(name="cube", asset="primitive/box", size=[0.05, 0.05, 0.05], pos=(0.0, 0.0, 0.0))],
    )
    return BatchSim.from_scene(cfg, n, nthread=threads, control=_absolute(), **backend)


def _absolute():
    from dexforge.sim.control import ControlSpec

    return ControlSpec(mode="both", action_type="absolute")


def _same_controls(sim, model, actions: np.ndarray) -> np.ndarray:
    """The ctrl sequence [n, T * frame_skip, nu] the batched API applies for absolute ``actions`` [T, n, A],
    so raw rollout simulates the same trajectories."""
    from dexforge.sim.control import action_to_targets

    steps, n, _ = actions.shape
    ctrl = np.broadcast_to(sim.layout.init_ctrl, (n, steps, model.nu)).copy()
    act = sim.layout.actuator_ids
    lo, hi = model.actuator_ctrlrange[act, 0], model.actuator_ctrlrange[act, 1]
    targets = np.broadcast_to(sim.layout.home_qpos, (n, sim.layout.num_joints)).copy()
    for t in range(steps):
        targets = action_to_targets(actions[t], targets, sim.free_joint_ids, sim.layout.joint_range, sim.control)
        ctrl[:, t, act] = np.clip(targets, lo, hi)
    return np.repeat(ctrl, sim.frame_skip, axis=1)


def _time_dexforge(sim, actions: np.ndarray) -> float:
    obj = sim.object_names[0]
    sim.reset()
    sim.step(actions[0])
    t0 = time.perf_counter()
    for a in actions:
        sim.step(a)
        _ = sim.robot_qpos, sim.fingertip_pose, sim.object_pose(obj), sim.contact_forces(obj)
    return time.perf_counter() - t0


def _time_rollout(model, roll, datas, state0: np.ndarray, control: np.ndarray) -> float:
    t0 = time.perf_counter()
    roll.rollout(model, datas, state0, control)
    return time.perf_counter() - t0


def _raw_model(sim):
    """The scene's model without dexforge's sensors/equalities, and its initial full-physics state."""
    if sim.scene is not None:
        model = sim.scene.model
        data = sim.scene.make_data()
    else:
        from dexforge.sim.layout import adroit_door_path

        model = mujoco.MjModel.from_xml_path(adroit_door_path())
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    return model, state


def _time_gymnasium(steps: int, seed: int) -> float:
    import gymnasium as gym
    import gymnasium_robotics  # noqa: F401  (registers the Adroit envs)

    env = gym.make("AdroitHandDoor-v1")
    env.reset(seed=seed)
    env.action_space.seed(seed)
    acts = [env.action_space.sample() for _ in range(steps)]
    t0 = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    dt = time.perf_counter() - t0
    env.close()
    return dt


def machine() -> str:
    """One line naming the machine the numbers come from."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load {load:.2f}, mujoco {mujoco.__version__}"


def run(cfg: BenchConfig | None = None, log=None) -> list[dict]:
    """Measure every (model, N) row; returns rows with the keys documented in the module docstring."""
    cfg = cfg or BenchConfig()
    rows: list[dict] = []
    gym_sps = None
    if "adroit_door" in cfg.models:
        gsteps = 500
        gym_sps = max(gsteps / _time_gymnasium(gsteps, cfg.seed) for _ in range(cfg.reps))
    for name in cfg.models:
        for n in cfg.num_envs:
            steps = max(cfg.min_steps, cfg.worlds_steps // n)
            sim = _make_sim(name, n, cfg.threads)
            rng = np.random.default_rng(cfg.seed)
            actions = rng.uniform(-1, 1, (steps, n, sim.action_dim))
            model, state0 = _raw_model(sim)
            ctrl = _same_controls(sim, model, actions)  # [n, steps * frame_skip, nu]
            state0 = np.ascontiguousarray(np.broadcast_to(state0, (n, state0.size)))
            datas = [mujoco.MjData(model) for _ in range(max(1, cfg.threads))]
            best_d, best_r = np.inf, np.inf
            with mujoco.rollout.Rollout(nthread=cfg.threads) as roll:
                _time_rollout(model, roll, datas, state0, ctrl[:, : sim.frame_skip])
                for _ in range(cfg.reps):
                    best_d = min(best_d, _time_dexforge(sim, actions))
                    best_r = min(best_r, _time_rollout(model, roll, datas, state0, ctrl))
            d_sps, r_sps = n * steps / best_d, n * steps / best_r
            g = gym_sps if name == "adroit_door" else None
            row = {
                "model": name,
                "num_envs": n,
                "device": "cpu-threads",
                "threads": cfg.threads,
                "dexforge_sps": round(d_sps, 1),
                "rollout_sps": round(r_sps, 1),
                "gymnasium_sps": None if g is None else round(g, 1),
                "ratio_rollout": round(d_sps / r_sps, 3),
                "ratio_gymnasium": None if g is None else round(d_sps / g, 3),
            }
            rows.append(row)
            if log is not None:
                log(row)
    return rows


@dataclass(frozen=True)
class WarpBenchConfig:
    """What ``dexforge bench sim --backend warp`` measures."""

    num_envs: tuple[int, ...] = (1, 16, 64)
    """World counts N (up to 8192 on a GPU)."""
    models: tuple[str, ...] = MODELS
    """``adroit_door`` and/or ``franka_leap_cube``."""
    device: str | None = None
    """Warp device (``cpu``, ``cuda:0``); None = Warp's preferred device."""
    steps: int = 10
    """Control steps per measurement (Warp on a CPU steps at tens of ms per physics step, so few)."""
    reps: int = 2
    """Repetitions; the best is reported."""
    threads: int = 2
    """Threads of the C-backend reference measured in the same run (``cpu_threads_sps``)."""
    seed: int = 0


def run_warp(cfg: WarpBenchConfig | None = None, log=None) -> list[dict]:
    """Env steps/s of ``BatchSim(backend="warp")`` per (model, N), every row naming its device.

    ``dexforge_sps``: through the public API (actions in; robot qpos, fingertip poses, object pose and
    contact forces out, as :func:`run`); ``physics_sps``: the same worlds stepped on the device with no
    host transfer (``frame_skip`` ``mujoco_warp.step`` calls per env step); ``first_step_s``: the first
    control step (kernel compile on a cold cache ``~/.cache/warp``, module load when warm);
    ``cpu_threads_sps``: the C backend on ``threads`` threads, same model and N, same run.
    """
    cfg = cfg or WarpBenchConfig()
    rows: list[dict] = []
    for name in cfg.models:
        for n in cfg.num_envs:
            sim = _make_sim(name, n, cfg.threads, backend="warp", device=cfg.device)
            rng = np.random.default_rng(cfg.seed)
            actions = rng.uniform(-1, 1, (cfg.steps, n, sim.action_dim))  # [T, N, A]
            t0 = time.perf_counter()
            sim.step(actions[0])
            first = time.perf_counter() - t0
            best_d = min(_time_dexforge(sim, actions) for _ in range(cfg.reps))
            best_p = min(sim.batch.advance(cfg.steps * sim.frame_skip) for _ in range(cfg.reps))
            ref = _make_sim(name, n, cfg.threads)
            c_steps = max(cfg.steps, 256 // n)
            c_actions = rng.uniform(-1, 1, (c_steps, n, ref.action_dim))
            best_c = min(_time_dexforge(ref, c_actions) for _ in range(max(cfg.reps, 3)))
            d_sps, c_sps = n * cfg.steps / best_d, n * c_steps / best_c
            row = {
                "model": name,
                "num_envs": n,
                "device": sim.device,
                "dexforge_sps": round(d_sps, 1),
                "physics_sps": round(n * cfg.steps / best_p, 1),
                "first_step_s": round(first, 2),
                "cpu_threads_sps": round(c_sps, 1),
                "ratio_cpu_threads": round(d_sps / c_sps, 4),
                "load": round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None,
            }
            rows.append(row)
            if log is not None:
                log(row)
    return rows


def alternatives(name: str = "adroit_door", n: int = 64, threads: int = 2, steps: int = 40, reps: int = 3) -> dict:
    """Env steps/s of the stepping back-ends considered for ``BatchSim`` (physics only, no readback).

    ``batch_persistent_vel`` (what BatchSim uses: ``mujoco.batch.Batch``, one MjData per world, poses
    recomputed at the new state), ``batch_shared_vel`` (one MjData per thread, poses recomputed), ``rollout_per_step`` (``mujoco.rollout`` once per
    control step carrying the state) and ``python_loop`` (``mj_step`` over N MjData in Python, 1 thread).
    """
    import mujoco.batch

    sim = _make_sim(name, n, threads)
    model, state0 = _raw_model(sim)
    fs = sim.frame_skip
    ctrl = np.broadcast_to(sim.layout.init_ctrl, (n, fs, model.nu)).copy()
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    vel = int(mujoco.mjtStage.mjSTAGE_VEL)

    def batch_run(persistent: bool, stage: int):
        b = mujoco.batch.Batch(model, n, nthread=threads, persistent=persistent)
        b.reset()
        start = b.state.copy()
        qpos, qvel, act = (mujoco.mjtState.mjSTATE_QPOS, mujoco.mjtState.mjSTATE_QVEL, mujoco.mjtState.mjSTATE_ACT)
        for comp in (qpos, qvel, act, mujoco.mjtState.mjSTATE_TIME):
            off, size = b._component(comp)  # the same start state as the other back-ends
            src_off = _state_offset(model, spec, comp)
            start[:, off : off + size] = state0[src_off : src_off + size]
        b.bind("ctrl")[:] = sim.layout.init_ctrl

        def f():
            b.state[:, : start.shape[1]] = start
            b.bind("ctrl")[:] = sim.layout.init_ctrl
            b.forward()
            for _ in range(steps):
                b.step(nstep=fs, stage=stage)

        return f

    def rollout_run():
        roll = mujoco.rollout.Rollout(nthread=threads)
        datas = [mujoco.MjData(model) for _ in range(threads)]

        def f():
            st = np.ascontiguousarray(np.broadcast_to(state0, (n, state0.size)))
            for _ in range(steps):
                out, _ = roll.rollout(model, datas, st, ctrl)
                st = out[:, -1]

        return f

    def loop_run():
        datas = [mujoco.MjData(model) for _ in range(n)]
        for d in datas:
            mujoco.mj_setState(model, d, state0, spec)

        def f():
            for _ in range(steps):
                for d in datas:
                    for _ in range(fs):
                        mujoco.mj_step(model, d)

        return f

    runs = {
        "batch_persistent_vel": batch_run(True, vel),
        "batch_shared_vel": batch_run(False, vel),
        "rollout_per_step": rollout_run(),
        "python_loop": loop_run(),
    }
    best = dict.fromkeys(runs, np.inf)
    for _ in range(reps):
        for k, f in runs.items():
            t0 = time.perf_counter()
            f()
            best[k] = min(best[k], time.perf_counter() - t0)
    return {"model": name, "num_envs": n, "threads": threads, **{k: round(n * steps / v, 1) for k, v in best.items()}}


def _state_offset(model, spec: int, component) -> int:
    """Offset of ``component`` inside a state vector of ``spec`` (components are stored in bit order)."""
    off = 0
    for bit in range(int(mujoco.mjtState.mjNSTATE)):
        c = 1 << bit
        if c == int(component):
            return off
        if spec & c:
            off += mujoco.mj_stateSize(model, c)
    raise ValueError(f"state component {component} not in spec {spec}")


def format_table(rows: list[dict]) -> str:
    """A Markdown table of benchmark rows (C-backend rows or ``run_warp`` rows)."""
    keys = ["model", "num_envs", "threads", "dexforge_sps", "rollout_sps", "gymnasium_sps", "ratio_rollout", "ratio_gymnasium"]
    if rows and "physics_sps" in rows[0]:
        keys = list(rows[0])
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        lines.append("| " + " | ".join("-" if r[k] is None else str(r[k]) for k in keys) + " |")
    return "\n".join(lines)
