"""From-scratch Δ-pose tasks on ``franka_gripper`` (no prior): one module per task, one registry.

Each module defines a :class:`~dexforge.learn.deltapose.DeltaPoseTask` subclass and registers a
:class:`ScratchTask` entry: the task class, its ``default_config()`` (a
:class:`~dexforge.learn.deltapose.DeltaPoseConfig`), its PPO hyperparameters and the env-step budget at which
its success is reported. ``make_task(name, **overrides)`` builds one; the CLI bench and the parameterized
test iterate :data:`SCRATCH_TASKS`.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass, replace

from dexforge.errors import ConfigError
from dexforge.registry import Registry


@dataclass(frozen=True)
class ScratchTask:
    """A registered from-scratch task."""

    cls: type
    """The :class:`~dexforge.learn.deltapose.DeltaPoseTask` subclass."""
    default_config: Callable
    """() -> :class:`~dexforge.learn.deltapose.DeltaPoseConfig` with the task's defaults."""
    ppo: Callable
    """() -> :class:`~dexforge.learn.ppo.PPOConfig` for this task."""
    budget: int
    """Env steps (summed over worlds) at which success is reported in the bench."""
    description: str = ""
    num_envs: int | None = None
    """Training worlds in the bench (None: the bench's ``scratch_envs``)."""


SCRATCH_TASKS: Registry[ScratchTask] = Registry("scratch task", ConfigError)
_loaded = False


def load_tasks() -> list[str]:
    """Import every task module of this package once; returns the registered names."""
    global _loaded
    if not _loaded:
        for m in pkgutil.iter_modules(__path__):
            if not m.name.startswith("_"):
                importlib.import_module(f"{__name__}.{m.name}")
        _loaded = True
    return SCRATCH_TASKS.names()


def make_task(name: str, **overrides):
    """Build task ``name`` with its default config, fields replaced by ``overrides`` (e.g. ``num_envs=64``)."""
    load_tasks()
    entry = SCRATCH_TASKS.get(name)
    cfg = entry.default_config()
    bad = [k for k in overrides if not hasattr(cfg, k)]
    if bad:
        raise ConfigError(f"unknown task config field(s) {', '.join(bad)}", "overrides")
    return entry.cls(replace(cfg, **overrides))
