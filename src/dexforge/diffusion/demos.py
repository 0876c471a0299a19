"""Demonstration sources per env: one collector each, looked up lazily by env key.

Every collector has the signature ``collect(n_episodes, *, seed=0, goal_set="full", keep_failures=False)
-> (TrajectoryDataset, stats: dict)`` and lives in the module that owns its controller, so a new env's
demonstrator is one entry in :data:`COLLECTORS`.
``goal_set`` chooses which goals the demonstrations cover: ``"full"`` (the training distribution of the
``*-full`` / door-90 tasks) or ``"train-half"`` (the half of the goal space a ``*-half`` task trains on; the
task is then evaluated on the other half).
"""

from __future__ import annotations

import importlib
from typing import Any

from dexforge.errors import ConfigError

GOAL_SETS = ("full", "train-half")

COLLECTORS: dict[str, str] = {
    "door": "dexforge.diffusion.data:collect_door_demos",
    "hammer": "dexforge.diffusion.mpc_hammer:collect_hammer_demos",
    "relocate": "dexforge.diffusion.scripted_adroit:collect_relocate_demos",
    "pen": "dexforge.diffusion.mpc_expert:collect_pen_demos",
    "block": "dexforge.diffusion.mpc_expert:collect_block_demos",
}
"""env key -> ``module:function`` of its demonstration collector."""

DEFAULT_EPISODES: dict[str, int] = {"door": 250, "hammer": 20, "relocate": 100, "pen": 30, "block": 20}
"""Attempts per env when ``--episodes`` is not given, sized to the collector's cost and keep rate on the
2-core CPU: door keeps ~92 % of 250 with the default variety (every attempt that opened the door, labelled;
~25 % with ``variety=False``, the reach-and-hold filter; 0.25-1.4 s per attempt depending on load), relocate ~93 % of 100 (~70 s), pen ~45 %
of 30 and block ~70 % of 20 (MPC, ~8-11 CPU s per episode), hammer ~80 % of 20 (MPC, ~27 CPU s per episode)."""


def collector(env: str):
    """The collector function for ``env`` (a clear error when the env or its demonstrator is missing)."""
    if env not in COLLECTORS:
        raise ConfigError(f"unknown env '{env}'; choose one of: {', '.join(COLLECTORS)}", path="--env")
    mod_name, fn_name = COLLECTORS[env].split(":")
    try:
        fn = getattr(importlib.import_module(mod_name), fn_name)
    except (ImportError, AttributeError):
        raise ConfigError(f"no demonstrator for '{env}' in this build; pass --minari <local dataset id>",
                          path="--env") from None
    return fn


def collect_demos(env: str, n_episodes: int, *, seed: int = 0, goal_set: str = "full",
                  keep_failures: bool = False, variety: bool = True) -> tuple[Any, dict]:
    """Run ``env``'s demonstrator for ``n_episodes``; returns (TrajectoryDataset, stats). ``variety`` (door
    only): perturbed attempts kept with their labels (``data.DoorVariety``); False: reach-and-hold 90° only."""
    if goal_set not in GOAL_SETS:
        raise ConfigError(f"unknown goal set '{goal_set}'; choose one of: {', '.join(GOAL_SETS)}", path="--goals")
    if env == "door" and goal_set != "full":
        raise ConfigError("door demonstrations cover the 90° goal only; use --goals full", path="--goals")
    fn = collector(env)
    kw: dict[str, Any] = {"seed": seed, "keep_failures": keep_failures}
    if env != "door":
        kw["goal_set"] = goal_set
    elif variety:
        from dexforge.diffusion.data import DoorVariety

        kw["variety"] = DoorVariety()
    return fn(n_episodes, **kw)
