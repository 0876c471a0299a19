"""Environments and goal-variant tasks for diffusion planning (task names are a contract).

All envs come from gymnasium-robotics. The planner state ``s`` is a slice of the observation so D4RL /
Minari Adroit data maps onto it unchanged. Door goal variants need the hinge to open past 90°, so
:func:`make_env` widens the ``door_hinge`` range to [0, 2.1] rad and the arm's ARRx/ARRy swing ranges
(so the arm can follow the handle past 90°) by writing ``model.jnt_range`` after the env is built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dexforge.errors import ConfigError

ENV_IDS = {
    "door": "AdroitHandDoor-v1",
    "hammer": "AdroitHandHammer-v1",
    "pen": "AdroitHandPen-v1",
    "relocate": "AdroitHandRelocate-v1",
    "block": "HandManipulateBlockRotateZ-v1",
}

DOOR_HINGE_RANGE = (0.0, 2.1)  # rad, widened from (0, 1.57)
DOOR_ARM_RANGES = {1: (-0.75, 1.2), 2: (-1.6, 0.75)}  # joint id -> widened range (ARRx, ARRy)


@dataclass(frozen=True)
class StateLayout:
    """Named index ranges inside the planner state vector ``s``."""

    dim: int
    """Length of ``s``."""
    hand: tuple[int, int]
    """[start, stop) of hand joint positions."""
    obj: tuple[int, ...]
    """Indices of object state entries (door hinge & latch, object position, ...)."""
    goal_idx: tuple[int, ...]
    """Indices compared against the task goal."""
    palm: tuple[int, int] | None = None
    """[start, stop) of the palm position (3), when the task has a contact phase."""
    contact: tuple[int, int] | None = None
    """[start, stop) of the object contact point (3): door handle, hammer handle, ball."""


LAYOUTS = {
    # door obs: qpos[1:28] (27), latch, hinge, palm(3), handle(3), palm-handle(3), open flag
    "door": StateLayout(dim=35, hand=(0, 27), obj=(27, 28), goal_idx=(28,), palm=(29, 32), contact=(32, 35)),
    # hammer obs: qpos[:-6] (26), qvel[-6:] (6), palm(3), obj(3), obj_rot(3), target(3), nail impact
    "hammer": StateLayout(dim=46, hand=(0, 26), obj=tuple(range(32, 46)), goal_idx=(45,), palm=(32, 35), contact=(35, 38)),
    # pen obs: qpos[:-6] (24), obj pos (3), obj vel (6), obj orient (3), desired orient (3), pos err, orient err
    "pen": StateLayout(dim=45, hand=(0, 24), obj=tuple(range(24, 45)), goal_idx=(33, 34, 35)),
    # relocate obs: qpos[:-6] (30), palm-obj (3), palm-target (3), obj-target (3)
    "relocate": StateLayout(dim=39, hand=(0, 30), obj=tuple(range(30, 39)), goal_idx=(36, 37, 38)),
    # block obs: observation (61) = hand qpos 24, hand qvel 24, obj pose 7, obj vel 6
    "block": StateLayout(dim=61, hand=(0, 24), obj=tuple(range(48, 61)), goal_idx=(51, 52, 53, 54)),
}


@dataclass(frozen=True)
class TaskSpec:
    """One evaluation task (a goal variant of an env)."""

    name: str
    """Contract task name, e.g. ``door-open-30``."""
    env: str
    """Env key: door|hammer|pen|relocate|block."""
    goal: float
    """Scalar goal for the goal index (door: hinge angle in rad; others: documented per task)."""
    in_training: bool
    """True when the goal lies in the training distribution of the demonstrations."""
    init_hinge: float = 0.0
    """Door only: hinge angle at reset (``door-close`` starts open)."""
    tolerance: float = 0.25
    """Success tolerance on the goal quantity (door: rad; 0.25 rad matches the env's own 1.35 rad bar at 90°)."""
    episode_steps: int = 200
    """Episode length in env steps."""
    horizon: int = 16
    """Planning horizon H."""
    replan: int = 8
    """Receding-horizon replanning period (executed actions per plan)."""
    notes: str = field(default="")
    """Human-readable description of the variant."""


def _door(name: str, deg: float | None, close: bool = False) -> TaskSpec:
    goal = 0.0 if close else math.radians(deg)
    return TaskSpec(
        name=name, env="door", goal=goal, in_training=(deg == 90), init_hinge=1.2 if close else 0.0,
        horizon=16, replan=8, notes="close the door from 69° open" if close else f"open the door to {deg}° and hold",
    )


TASKS: dict[str, TaskSpec] = {
    **{f"door-open-{d}": _door(f"door-open-{d}", d) for d in (30, 50, 70, 90, 110)},
    "door-close": _door("door-close", None, close=True),
    "hammer-full": TaskSpec("hammer-full", "hammer", 1.0, True, notes="drive the nail fully (env success)"),
    "hammer-half": TaskSpec("hammer-half", "hammer", 0.5, False, notes="drive the nail halfway and stop"),
    "pen-full": TaskSpec("pen-full", "pen", 1.0, True, notes="full re-orientation (env success)"),
    "pen-half": TaskSpec("pen-half", "pen", -1.0, False, notes="targets on the left hemisphere only"),
    "relocate-full": TaskSpec("relocate-full", "relocate", 1.0, True, notes="env success"),
    "relocate-half": TaskSpec("relocate-half", "relocate", -1.0, False, notes="targets on the left half of the table"),
    "block-rotz": TaskSpec("block-rotz", "block", 1.0, True, notes="rotate-z (env success)"),
    "block-rotz-half": TaskSpec("block-rotz-half", "block", -1.0, False, notes="negative target yaw only"),
}


def get_task(name: str) -> TaskSpec:
    """Look a task up by its contract name."""
    try:
        return TASKS[name]
    except KeyError:
        raise ConfigError(f"unknown task '{name}'; choose one of: {', '.join(TASKS)}", path="--task") from None


def make_env(env: str, max_episode_steps: int = 200, seed: int | None = None):
    """Build the gymnasium env for ``env`` (door widened, block shimmed). Returns the wrapped env."""
    if env not in ENV_IDS:
        raise ConfigError(f"unknown env '{env}'; choose one of: {', '.join(ENV_IDS)}", path="--env")
    import gymnasium as gym
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    if env == "block":
        from dexforge.diffusion.compat import apply_shadow_hand_shim

        apply_shadow_hand_shim()
    e = gym.make(ENV_IDS[env], max_episode_steps=max_episode_steps)
    if env == "door":
        widen_door(e.unwrapped.model)
    if seed is not None:
        e.reset(seed=seed)
    return e


def widen_door(model) -> None:
    """Widen the door hinge (to 120°) and the arm's swing ranges in place."""
    import mujoco

    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "door_hinge")
    model.jnt_range[jid] = DOOR_HINGE_RANGE
    for j, rng in DOOR_ARM_RANGES.items():
        model.jnt_range[j] = rng


def obs_to_state(env: str, obs) -> np.ndarray:
    """Planner state from a raw observation (dict observations use their ``observation`` entry)."""
    if isinstance(obs, dict):
        obs = obs["observation"]
    obs = np.asarray(obs, dtype=np.float32)
    return obs[..., : LAYOUTS[env].dim]


def reset_task(e, task: TaskSpec, seed: int) -> np.ndarray:
    """Reset ``e`` for ``task`` (door-close opens the door first) and return the planner state."""
    obs, _ = e.reset(seed=seed)
    if task.env == "door" and task.init_hinge:
        u = e.unwrapped
        st = u.get_env_state()
        st["qpos"][28] = task.init_hinge
        st["qpos"][29] = 0.0
        u.set_env_state(st)
        obs = u._get_obs()
    return obs_to_state(task.env, obs)


def task_success(task: TaskSpec, e, info: dict) -> bool:
    """Success at the end of an episode."""
    if task.env == "door":
        hinge = float(e.unwrapped.data.qpos[28])
        return abs(hinge - task.goal) <= task.tolerance
    flag = info.get("success", info.get("is_success", False))
    return bool(flag)


def door_hinge(e) -> float:
    """Current door hinge angle (rad)."""
    return float(e.unwrapped.data.qpos[28])
