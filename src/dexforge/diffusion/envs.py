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
    """[start, stop) of the object contact point (3): door handle, hammer handle."""
    palm_rel: tuple[int, int] | None = None
    """[start, stop) of a palm-minus-contact vector (3) already in ``s`` (relocate: palm − ball)."""
    goal_kind: str = "vector"
    """How :func:`goal_quantity` reads ``goal_idx``: ``vector`` (the entries as they are) or ``yaw`` (the
    z-rotation angle of the quaternion (w, x, y, z) at ``goal_idx``)."""


LAYOUTS = {
    # door obs: qpos[1:28] (27), latch, hinge, palm(3), handle(3), palm-handle(3), open flag
    "door": StateLayout(dim=35, hand=(0, 27), obj=(27, 28), goal_idx=(28,), palm=(29, 32), contact=(32, 35)),
    # hammer obs: qpos[:-6] = hand (26) + nail slide (1), hammer qvel (6), palm (3), hammer pos (3),
    # hammer euler (3), nail head (3), nail impact (1); the goal quantity is the nail's slide depth (m)
    "hammer": StateLayout(dim=46, hand=(0, 26), obj=(26, *range(36, 39), *range(42, 45)), goal_idx=(26,), palm=(33, 36),
                          contact=(36, 39)),
    # pen obs: qpos[:-6] (24), obj pos (3), obj vel (6), obj orient (3), desired orient (3), pos err, orient err
    "pen": StateLayout(dim=45, hand=(0, 24), obj=(*range(24, 27), *range(33, 36)), goal_idx=(33, 34, 35)),
    # relocate obs: qpos[:-6] (30), palm-obj (3), palm-target (3), obj-target (3); goal: obj-target -> 0
    "relocate": StateLayout(dim=39, hand=(0, 30), obj=tuple(range(36, 39)), goal_idx=(36, 37, 38),
                            palm_rel=(30, 33)),
    # block obs: hand qpos (24), hand qvel (24), object qvel (6), object pos (3) + quat (w, x, y, z) (4)
    "block": StateLayout(dim=61, hand=(0, 24), obj=tuple(range(54, 61)), goal_idx=(57, 58, 59, 60), goal_kind="yaw"),
}

GOAL_SETS = ("full", "train-half", "test-half")
"""Goal sets of :func:`set_goal`: the env's full goal range, the half a ``*-half`` task trains on, the other half."""

HAMMER_FULL_DEPTH = 0.09
"""Nail slide depth (m) of a full drive: the ``nail_dir`` stop, 1 mm from the env's ``nail_goal`` site."""
HAMMER_HALF_DEPTH = 0.045
"""Nail slide depth (m) of the half drive (half of the 0.09 m travel)."""
HAMMER_HALF_TOL = 0.01
"""Half-drive success: final depth within this of :data:`HAMMER_HALF_DEPTH` (the env's own 1 cm bar)."""


@dataclass(frozen=True)
class TaskSpec:
    """One evaluation task (a goal variant of an env)."""

    name: str
    """Contract task name, e.g. ``door-open-30``."""
    env: str
    """Env key: door|hammer|pen|relocate|block."""
    goal: float
    """Fixed scalar goal (door: hinge angle in rad; hammer: nail depth in m); NaN where the goal is drawn per
    episode by :func:`set_goal` (pen, relocate, block)."""
    in_training: bool
    """True when the goal lies in the training distribution of the demonstrations."""
    init_hinge: float = 0.0
    """Door only: hinge angle at reset (``door-close`` starts open)."""
    tolerance: float = 0.25
    """Success tolerance on the goal quantity (door: rad, 0.25 rad matches the env's own 1.35 rad bar at 90°;
    hammer-half: m); the other tasks use the env's own success flag."""
    episode_steps: int = 200
    """Episode length in env steps."""
    horizon: int = 16
    """Planning horizon H."""
    replan: int = 8
    """Receding-horizon replanning period (executed actions per plan)."""
    notes: str = field(default="")
    """Human-readable description of the variant."""
    goal_set: str = "full"
    """Non-door tasks: which goal set :func:`set_goal` draws the episode's goal from (``full`` | ``test-half``)."""


def _door(name: str, deg: float | None, close: bool = False) -> TaskSpec:
    goal = 0.0 if close else math.radians(deg)
    return TaskSpec(
        name=name, env="door", goal=goal, in_training=(deg == 90), init_hinge=1.2 if close else 0.0,
        horizon=16, replan=8, notes="close the door from 69° open" if close else f"open the door to {deg}° and hold",
    )


TASKS: dict[str, TaskSpec] = {
    **{f"door-open-{d}": _door(f"door-open-{d}", d) for d in (30, 50, 70, 90, 110)},
    "door-close": _door("door-close", None, close=True),
    "hammer-full": TaskSpec("hammer-full", "hammer", HAMMER_FULL_DEPTH, True,
                            notes="drive the nail fully (env success: nail head within 1 cm of the goal)"),
    "hammer-half": TaskSpec("hammer-half", "hammer", HAMMER_HALF_DEPTH, False, tolerance=HAMMER_HALF_TOL,
                            goal_set="test-half", notes="drive the nail halfway (4.5 cm) and stop"),
    "pen-full": TaskSpec("pen-full", "pen", math.nan, True, notes="full re-orientation (env success)"),
    "pen-half": TaskSpec("pen-half", "pen", math.nan, False, goal_set="test-half",
                         notes="target orientations on the left hemisphere (x < 0); training: right (x > 0)"),
    "relocate-full": TaskSpec("relocate-full", "relocate", math.nan, True, notes="env success (ball within 10 cm)"),
    "relocate-half": TaskSpec("relocate-half", "relocate", math.nan, False, goal_set="test-half",
                              notes="targets on the left half of the table (x < 0); training: right half"),
    "block-rotz": TaskSpec("block-rotz", "block", math.nan, True, notes="rotate-z (env success)"),
    "block-rotz-half": TaskSpec("block-rotz-half", "block", math.nan, False, goal_set="test-half",
                                notes="negative target yaw; training: positive yaw"),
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


def _rng(rng) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def set_goal(env: str, e, goal_set: str, rng) -> np.ndarray:
    """Set the episode's goal on a freshly reset gymnasium-robotics env ``e`` and return the goal vector.

    ``goal_set``: ``full`` (the env's own range), ``train-half`` (the half a ``*-half`` task trains on) or
    ``test-half`` (the other half). ``rng``: a ``np.random.Generator`` or a seed. Returned goal vector:

    * ``pen``: the desired pen axis (3, unit; the env's ``desired_orien``). The target body is rotated by
      Euler (a, b, 0) with a, b ~ U(-1, 1) as the env does; the axis' x component is 0.84·sin-like in b, so
      ``train-half`` draws b ∈ (0, 1] (right hemisphere, axis x > 0), ``test-half`` b ∈ [-1, 0) (x < 0).
    * ``relocate``: the target position in the world (3). x ∈ [-0.2, 0.2], y ∈ [-0.2, 0.2], z ∈ [0.15, 0.35]
      as the env; ``train-half`` x ∈ [0.02, 0.2] (right half of the table), ``test-half`` x ∈ [-0.2, -0.02].
    * ``block``: [yaw] (rad); the env's ``goal`` quaternion becomes a pure z-rotation by yaw (position part
      unchanged, ignored by Rotate-Z). ``full`` yaw ∈ [-π, π), ``train-half`` (0, π), ``test-half`` (-π, 0).
    * ``hammer``: [nail depth] (m). Nothing in the env changes: ``full`` and ``train-half`` (a half drive is
      trained on full drives) return :data:`HAMMER_FULL_DEPTH`, ``test-half`` :data:`HAMMER_HALF_DEPTH`.
    * ``door``: [hinge goal] = [1.57] (the 90° training goal) for every goal set.
    """
    if goal_set not in GOAL_SETS:
        raise ConfigError(f"unknown goal set '{goal_set}'; choose one of: {', '.join(GOAL_SETS)}", path="--goals")
    rng = _rng(rng)
    u = e.unwrapped
    half = {"full": 0, "train-half": 1, "test-half": -1}[goal_set]
    if env == "door":
        return np.array([math.radians(90)])
    if env == "hammer":
        return np.array([HAMMER_HALF_DEPTH if half < 0 else HAMMER_FULL_DEPTH])
    if env == "pen":
        import mujoco
        from gymnasium_robotics.utils.rotations import euler2quat

        a = rng.uniform(-1.0, 1.0)
        b = rng.uniform(-1.0, 1.0) if half == 0 else half * rng.uniform(0.02, 1.0)
        u.model.body_quat[u.target_obj_body_id] = euler2quat(np.array([a, b, 0.0]))
        mujoco.mj_forward(u.model, u.data)
        return np.asarray(u._get_obs()[36:39], dtype=np.float64).copy()
    if env == "relocate":
        import mujoco

        x = rng.uniform(-0.2, 0.2) if half == 0 else half * rng.uniform(0.02, 0.2)
        u.model.site_pos[u.target_obj_site_id] = (x, rng.uniform(-0.2, 0.2), rng.uniform(0.15, 0.35))
        mujoco.mj_forward(u.model, u.data)
        return u.data.site_xpos[u.target_obj_site_id].copy()
    if env == "block":
        yaw = rng.uniform(-math.pi, math.pi) if half == 0 else half * rng.uniform(0.02, math.pi)
        g = np.asarray(u.goal, dtype=np.float64).copy()
        g[3:] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        u.goal = g
        return np.array([yaw])
    raise ConfigError(f"unknown env '{env}'; choose one of: {', '.join(ENV_IDS)}", path="--env")


def goal_dim(env: str) -> int:
    """Length of :func:`goal_quantity` for ``env`` (door, hammer, block: 1; pen, relocate: 3)."""
    L = LAYOUTS[env]
    return 1 if L.goal_kind == "yaw" else len(L.goal_idx)


def quat_yaw(q):
    """Z-rotation angle (rad) of quaternions (w, x, y, z) in the last axis; numpy or torch."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    if isinstance(q, np.ndarray):
        return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    import torch

    return torch.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def goal_quantity(env: str, states):
    """The goal quantity of planner states [..., S] -> [..., K] (numpy or torch): door hinge, hammer nail
    depth, pen axis, relocate ball − target, block yaw."""
    L = LAYOUTS[env]
    idx = list(L.goal_idx)
    if L.goal_kind == "yaw":
        return quat_yaw(states[..., idx])[..., None]
    return states[..., idx]


def goal_difference(env: str, target, q):
    """``target − q`` of goal quantities [..., K] (numpy), wrapped to (-π, π] for yaw goals (block)."""
    diff = np.asarray(target, dtype=np.float64) - np.asarray(q, dtype=np.float64)
    if LAYOUTS[env].goal_kind == "yaw":
        diff = np.arctan2(np.sin(diff), np.cos(diff))
    return diff


def planner_goal(env: str, goal: np.ndarray) -> np.ndarray:
    """The target of :func:`goal_quantity` [K] for an env goal vector from :func:`set_goal` (relocate's
    quantity is ball − target, so its target is 0; the others are the goal vector itself)."""
    goal = np.asarray(goal, dtype=np.float64).reshape(-1)
    if env == "relocate":
        return np.zeros(3)
    return goal


def reset_episode(e, task: TaskSpec, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Reset ``e`` for ``task`` and set its goal; returns (planner state [S], planner goal [K]).

    Door: door-close opens the door first; the goal is the task's hinge angle. Other envs: the goal is drawn
    by :func:`set_goal` from the task's goal set with a generator seeded by ``seed``."""
    obs, _ = e.reset(seed=seed)
    u = e.unwrapped
    if task.env == "door":
        if task.init_hinge:
            st = u.get_env_state()
            st["qpos"][28] = task.init_hinge
            st["qpos"][29] = 0.0
            u.set_env_state(st)
            obs = u._get_obs()
        return obs_to_state(task.env, obs), np.array([task.goal])
    g = set_goal(task.env, e, task.goal_set, np.random.default_rng([seed, 7]))
    if task.env == "hammer":
        g = np.array([task.goal])
    obs = u._get_obs()
    return obs_to_state(task.env, obs), planner_goal(task.env, g)


def reset_task(e, task: TaskSpec, seed: int) -> np.ndarray:
    """Reset ``e`` for ``task`` (door-close opens the door first; other envs get their goal) -> planner state."""
    return reset_episode(e, task, seed)[0]


def hammer_depth(e) -> float:
    """Current nail slide depth (m) in the hammer env (0 at reset, 0.09 at the stop)."""
    return float(e.unwrapped.data.qpos[26])


def task_success(task: TaskSpec, e, info: dict) -> bool:
    """Success at the end of an episode: door within ``tolerance`` of the hinge goal; hammer-half final
    nail depth within ``tolerance`` of the half depth (so over-driving fails); otherwise the env's own flag
    (hammer-full: nail head within 1 cm of the goal; pen: axis cosine > 0.95 and position within 7.5 cm;
    relocate: ball within 10 cm of the target; block: rotation within 0.1 rad)."""
    if task.env == "door":
        hinge = float(e.unwrapped.data.qpos[28])
        return abs(hinge - task.goal) <= task.tolerance
    if task.env == "hammer" and task.goal_set == "test-half":
        return abs(hammer_depth(e) - task.goal) <= task.tolerance
    if task.env == "block":
        u = e.unwrapped
        return bool(u._is_success(u._get_achieved_goal(), u.goal))
    flag = info.get("success", info.get("is_success", False))
    return bool(flag)


def door_hinge(e) -> float:
    """Current door hinge angle (rad)."""
    return float(e.unwrapped.data.qpos[28])
