"""``dexforge bench ppo``: PPO training throughput beside the simulator's own rate, and from-scratch learning.

Throughput rows (``kind: "throughput"``), per stage and N: ``train_sps`` is :func:`dexforge.learn.ppo.train`'s
env steps per second over a whole iteration (rollout + update; median over the iterations after the first,
a warm-up); after every iteration a twin :class:`VecTask` (same scene, N, control mode, reward and success
code, observations) steps ``n_steps`` steps with uniform random actions, and ``sim_sps`` is the median of those
windows (every window in ``sim_windows_sps``); ``ratio`` is the median of each iteration's rate over its own
window's (``ratio_range`` the smallest and largest; the iterations' rates in ``train_windows_sps``), so both sides of a ratio share the load of their minute.
``ratio_own_actions``: the share of each iteration spent inside ``task.step`` (median), i.e. the ratio against a
simulator stepping the trainer's own actions from the same states (``sim_own_sps``); it isolates the
trainer's overhead, which ``ratio`` mixes with how much more the physics costs on the policy's actions than
on random ones (measured on ``delta_pose``: contacts). ``sb3_sps`` / ``sb3_ratio`` / ``sb3_ratio_own_actions``:
SB3's PPO measured the same way, same hyperparameters, same task. Stages:

* ``joint_delta``: a GenDexHand approach stage (``franka_leap`` + apple, control mode ``both``, joint-delta
  actions, palm-to-target reward and success) as :class:`~dexforge.learn.stage_task.StageTask`;
* ``delta_pose``: the from-scratch ``push`` task (``franka_gripper``, Δ-pose actions through the batched IK).

Learning rows (``kind: "scratch"``), per registered from-scratch task and trainer (``dexforge`` | ``sb3``):
``num_envs`` training worlds (the task's own or ``scratch_envs``), ``env_steps`` trained (the task's budget),
``success_rate`` of the deterministic policy over ``eval_envs`` (256) fresh worlds (another seed), ``zero_action_success``
(holding still) on the same worlds, ``seconds`` and the curve. With ``resume`` both trainers' runs in ``work``
are picked up: dexforge's continues to the budget, SB3's is evaluated when its budget, seed and
hyperparameters match (``reused``), else retrained.
"""

from __future__ import annotations

import json
import os
import platform
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dexforge.learn.ppo import PPOConfig

QUICK_TASKS = ("reach", "push")
FULL_TASKS = ("reach", "push", "lift")
STAGES = ("joint_delta", "delta_pose")


@dataclass
class PPOBenchConfig:
    """What ``dexforge bench ppo`` measures."""

    quick: bool = False
    """Reach and push only (lift runs in the full bench)."""
    num_envs: tuple[int, ...] = (64, 256)
    """World counts of the throughput rows."""
    stages: tuple[str, ...] = STAGES
    """Throughput stages (``joint_delta``, ``delta_pose``)."""
    tasks: tuple[str, ...] | None = None
    """From-scratch tasks (None: reach, push; plus lift unless ``quick``)."""
    iterations: int = 8
    """PPO iterations per throughput row (the first is warm-up), each followed by its sim window."""
    sim_threads: int = 2
    """Simulation threads."""
    torch_threads: int = 1
    """``torch.set_num_threads`` during the rollout (measured: 1 beats 2 when the sim uses both cores); the
    update's threads are ``PPOConfig.update_threads`` (chosen by timing)."""
    sb3: bool = True
    """Also measure SB3 (throughput and learning, same budget)."""
    scratch_envs: int = 64
    """Worlds of the from-scratch training runs of a task that names none (``ScratchTask.num_envs``)."""
    eval_envs: int = 256
    """Fresh worlds (seed ``seed + 1000``) on which every from-scratch success rate is measured (256: at 64, one
    episode is 0.016 and the two trainers' push rates differed by one episode, inside the sampling noise)."""
    budgets: dict[str, int] = field(default_factory=dict)
    """Task -> env-step budget overriding the registry's."""
    seed: int = 0
    """Training seed (evaluation worlds use ``seed + 1000``)."""
    work: str | None = None
    """Directory for run artifacts (None: a temporary directory)."""
    resume: bool = False
    """Continue the from-scratch dexforge runs found in ``work`` (a finished run is evaluated, not retrained;
    its ``seconds`` come from its ``training.json``), and evaluate the SB3 runs kept there with the same
    budget, seed and hyperparameters instead of retraining them (``reused``; seconds from their ``sb3.json``)."""


def machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load {load:.2f}"


def _load() -> float:
    return round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else float("nan")


# ------------------------------------------------------------------------------------------------ stages
def approach_stage_functions():
    """The joint-delta stage's reward / success / observation code (an approach stage: palm to target)."""
    from dexforge.rewards.codegen import StageFunctions

    def reward(env, action):
        d = torch.linalg.norm(env.palm_pos - env.target_pos, dim=-1)  # [N]
        terms = {"reach": 1.0 - torch.tanh(10.0 * d), "action": (action**2).sum(-1)}
        return terms["reach"] - 0.01 * terms["action"], terms

    def success(env):
        d = torch.linalg.norm(env.palm_pos - env.target_pos, dim=-1)
        return {"success": d < 0.02, "fail": torch.zeros_like(d, dtype=torch.bool)}

    def obs(env):
        return {"to_target": env.target_pos - env.palm_pos}

    return StageFunctions(reward, success, obs, {"reach": 1.0, "action": -0.01})


def make_stage_task(stage: str, num_envs: int, *, sim_threads: int = 2, seed: int = 0):
    """The throughput bench's VecTask for ``stage`` at ``num_envs`` worlds."""
    if stage == "delta_pose":
        from dexforge.learn.scratch import make_task

        return make_task("push", num_envs=num_envs, nthread=sim_threads, seed=seed)
    if stage != "joint_delta":
        from dexforge.errors import ConfigError

        raise ConfigError(f"unknown stage '{stage}' (stages: {', '.join(STAGES)})", "stages")
    from dexforge.learn.stage_env import StageEnv
    from dexforge.learn.stage_task import StageTask
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    cfg = SceneConfig(robot={"name": "franka_leap"},
                      objects=[{"name": "apple", "asset": "everyday/apple", "pos": [0.15, 0.25, 0.0]}])
    sim = BatchSim.from_scene(cfg, num_envs, nthread=sim_threads, seed=seed)
    p0, q0 = sim.palm_pos[0], sim.palm_quat[0]
    tgt = (np.array([p0 + [0.05, 0.0, -0.08]]), np.array([q0]))
    env = StageEnv(sim, approach_stage_functions(), control_mode="both", episode_steps=50, targets=tgt,
                   start_states=sim.get_state()[:1], seed=seed, action_type="delta")
    return StageTask(env)


def sim_rate(task, steps: int, seed: int = 0) -> float:
    """Env steps/s of ``task.step`` with uniform random actions (reward, success, obs and resets included)."""
    return _SimWindow(task, seed)(max(4, steps // task.num_envs))


class _SimWindow:
    """``window(k)``: env steps/s of ``k`` steps of ``task`` with uniform random actions (a continuing episode
    stream: the task is reset once, on the first window)."""

    def __init__(self, task, seed: int):
        self.task, self.gen, self.started = task, torch.Generator().manual_seed(seed), False

    def __call__(self, k: int) -> float:
        task, n = self.task, self.task.num_envs
        if not self.started:
            task.reset()
            self.started = True
        acts = torch.rand((k, n, task.num_actions), generator=self.gen) * 2 - 1  # [k, N, A]
        t0 = time.perf_counter()
        with torch.inference_mode():
            for i in range(k):
                task.step(acts[i])
        return k * n / (time.perf_counter() - t0)


def _paired(train_sps: list[float], sim_sps: list[float]) -> float:
    """Median over iterations of (trainer rate / the sim window measured right after it)."""
    return float(np.median([t / x for t, x in zip(train_sps, sim_sps, strict=True)]))


def throughput_row(stage: str, n: int, cfg: PPOBenchConfig, work: Path, ppo: PPOConfig | None = None) -> dict:
    """One throughput row. The simulator's rate is measured on a twin task (same scene, N, control mode, reward
    and success code; seed + 1) with random actions in a window of ``n_steps`` steps right after every
    training iteration, so each iteration has its own sim window under the same load; ``ratio`` is the median
    over iterations (the first is warm-up) of the iteration's rate over its window's. Measured: on this shared
    2-core machine windows a minute apart differed by up to 1.7x in one row, so a best-of-windows ratio moved
    with the noise."""
    from dexforge.learn.ppo import train

    ppo = replace(ppo or PPOConfig(), threads=cfg.torch_threads)
    task = make_stage_task(stage, n, sim_threads=cfg.sim_threads, seed=cfg.seed)
    twin = _SimWindow(make_stage_task(stage, n, sim_threads=cfg.sim_threads, seed=cfg.seed + 1), cfg.seed)
    steps = ppo.n_steps * n * cfg.iterations
    load0 = _load()
    torch.set_num_threads(cfg.torch_threads)
    twin(ppo.n_steps)  # warm-up
    sims: list[float] = []
    res = train(task, ppo, work / f"tp_{stage}_{n}", total_env_steps=steps, seed=cfg.seed, progress=False,
                on_iteration=lambda _row: sims.append(twin(ppo.n_steps)))
    hist, sim_w = res.history[1:], sims[1:]  # the first iteration is warm-up
    it_sps = [h["sps"] for h in hist]
    own = [h["task_seconds"] / (h["rollout_seconds"] + h["update_seconds"]) for h in hist]
    pairs = [t / x for t, x in zip(it_sps, sim_w, strict=True)]
    update_share = float(np.mean([h["update_seconds"] / (h["rollout_seconds"] + h["update_seconds"]) for h in hist]))
    row: dict[str, Any] = {"kind": "throughput", "stage": stage, "num_envs": n,
                           "train_sps": round(float(np.median(it_sps)), 1),
                           "sim_sps": round(float(np.median(sim_w)), 1), "ratio": round(_paired(it_sps, sim_w), 3),
                           "ratio_range": [round(min(pairs), 3), round(max(pairs), 3)],
                           "ratio_own_actions": round(float(np.median(own)), 3),
                           "sim_own_sps": round(float(np.median([ppo.n_steps * n / h["task_seconds"] for h in hist])), 1),
                           "update_share": round(update_share, 3),
                           "update_threads": sorted({int(h["update_threads"]) for h in hist})}
    if cfg.sb3:
        from dexforge.learn.sb3_compare import train_sb3

        secs: list[float] = []
        task_secs: list[float] = []
        sb3_sims: list[float] = []
        train_sb3(task, ppo, total_env_steps=steps, seed=cfg.seed, iteration_seconds=secs,
                  between_iterations=lambda: sb3_sims.append(twin(ppo.n_steps)), iteration_task_seconds=task_secs)
        sb3 = [ppo.n_steps * n / x for x in secs[1:]]
        if sb3:
            row["sb3_sps"] = round(float(np.median(sb3)), 1)
            row["sb3_ratio"] = round(_paired(sb3, sb3_sims[1:len(sb3) + 1]), 3)
            row["sb3_ratio_own_actions"] = round(float(np.median([t / x for t, x in zip(task_secs[1:], secs[1:], strict=True)])), 3)
    row.update({"n_steps": ppo.n_steps, "batch_size": ppo.batch_size, "n_epochs": ppo.n_epochs,
                "iterations": len(it_sps), "train_windows_sps": [round(x, 1) for x in it_sps],
                "sim_windows_sps": [round(x, 1) for x in sim_w]})
    row["load"] = [load0, _load()]
    return row


# ------------------------------------------------------------------------------------------------ scratch
def scratch_rows(name: str, cfg: PPOBenchConfig, work: Path, log: Callable[[dict], None] | None = None) -> list[dict]:
    """Train ``name`` from scratch with dexforge's PPO (and SB3) on its budget; evaluate on fresh worlds."""
    from dexforge.learn.ppo import load_policy, train
    from dexforge.learn.scratch import SCRATCH_TASKS, load_tasks, make_task
    from dexforge.learn.vec_eval import evaluate, zero_actions

    load_tasks()
    entry = SCRATCH_TASKS.get(name)
    budget = int(cfg.budgets.get(name, entry.budget))
    ppo = replace(entry.ppo(), threads=cfg.torch_threads)
    n = entry.num_envs or cfg.scratch_envs
    ev = make_task(name, num_envs=cfg.eval_envs, nthread=cfg.sim_threads, seed=cfg.seed + 1000)
    base = evaluate(ev, zero_actions(ev)).success_rate
    rows = []
    t0, load0 = time.perf_counter(), _load()
    task = make_task(name, num_envs=n, nthread=cfg.sim_threads, seed=cfg.seed)
    run_dir = work / f"scratch_{name}"
    res = train(task, ppo, run_dir, total_env_steps=budget, seed=cfg.seed, progress=True, resume=cfg.resume)
    train_seconds = json.loads((run_dir / "training.json").read_text())["seconds"]
    r = evaluate(ev, load_policy(run_dir))
    curve = [[int(h["env_steps"]), round(h.get("rollout/success_rate", float("nan")), 3)] for h in res.history]
    rows.append({"kind": "scratch", "task": name, "trainer": "dexforge", "num_envs": n, "env_steps": res.env_steps,
                 "success_rate": round(r.success_rate, 3), "zero_action_success": round(base, 3),
                 "episodes": r.episodes, "train_seconds": round(train_seconds, 1),
                 "seconds": round(time.perf_counter() - t0, 1), "resumed_steps": res.env_steps - res.new_env_steps,
                 "load": [load0, _load()], "curve": curve[:: max(1, len(curve) // 40)]})
    if log:
        log(rows[-1])
    if cfg.sb3:
        from dexforge.learn.sb3_compare import load_sb3, train_sb3

        t0, load0 = time.perf_counter(), _load()
        task = make_task(name, num_envs=n, nthread=cfg.sim_threads, seed=cfg.seed)
        torch.set_num_threads(cfg.torch_threads)
        sb3_dir = work / f"sb3_{name}"
        kept = load_sb3(sb3_dir, task) if cfg.resume else None
        same = kept is not None and kept[1].get("budget") == budget and kept[1].get("seed") == cfg.seed \
            and kept[1].get("ppo") == ppo.to_dict()
        if same:  # a finished SB3 run with this budget, seed and config: evaluate it, do not retrain
            pol, train_seconds, done = kept[0], float(kept[1]["seconds"]), int(kept[1]["env_steps"])
        else:
            pol, train_seconds, done = train_sb3(task, ppo, total_env_steps=budget, seed=cfg.seed, save_dir=sb3_dir)
        r = evaluate(ev, pol)
        rows.append({"kind": "scratch", "task": name, "trainer": "sb3", "num_envs": n, "env_steps": done,
                     "success_rate": round(r.success_rate, 3), "zero_action_success": round(base, 3),
                     "episodes": r.episodes, "train_seconds": round(train_seconds, 1),
                     "seconds": round(time.perf_counter() - t0, 1), "reused": same, "load": [load0, _load()]})
        if log:
            log(rows[-1])
    return rows


def run(cfg: PPOBenchConfig | None = None, log: Callable[[dict], None] | None = None) -> dict[str, Any]:
    """Every throughput row, then every from-scratch task; ``{"machine", "rows"}``."""
    cfg = cfg or PPOBenchConfig()
    tasks = cfg.tasks if cfg.tasks is not None else (QUICK_TASKS if cfg.quick else FULL_TASKS)
    old = torch.get_num_threads()
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="dexforge_bench_ppo_") as tmp:
        work = Path(cfg.work) if cfg.work else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        try:
            for stage in cfg.stages:
                for n in cfg.num_envs:
                    rows.append(throughput_row(stage, n, cfg, work))
                    if log:
                        log(rows[-1])
            for name in tasks:
                rows += scratch_rows(name, cfg, work, log)
        finally:
            torch.set_num_threads(old)
    return {"machine": machine(), "quick": cfg.quick, "rows": rows}
