"""Atomic actions, one module each (``dexforge/actions/<name>.py``), in one registry (:data:`ACTIONS`).

Adding an action = adding one module that subclasses :class:`~dexforge.actions.base.Action` and decorates it
with :func:`~dexforge.actions.base.register`; every public module of this package is imported on first use
(modules whose name starts with ``_`` hold shared bases). The offline reward responders, the decomposer, the
prompts' list of actions and the trainer read this registry. See ``docs/actions.md``.
"""

from __future__ import annotations

import importlib
import pkgutil

from dexforge.actions.base import ACTIONS, Action, ActionConfig, StepContext, register

_INFRA = {"base", "codegen", "facts", "goals", "responders", "stage"}
_loaded = False


def load_actions() -> list[str]:
    """Import every action module of this package once; returns the registered names."""
    global _loaded
    if not _loaded:
        for m in pkgutil.iter_modules(__path__):
            if not m.name.startswith("_") and m.name not in _INFRA:
                importlib.import_module(f"{__name__}.{m.name}")
        _loaded = True
    return ACTIONS.names()


def get_action(name: str) -> Action:
    """The registered action ``name`` (a :class:`~dexforge.errors.ConfigError` naming the known ones)."""
    load_actions()
    return ACTIONS.get(name)


def action_names() -> list[str]:
    return load_actions()


def actions_list() -> str:
    """``name: summary`` lines of every action (for prompts and docs)."""
    return "\n".join(f"- {n}: {ACTIONS.get(n).summary}" for n in load_actions())


load_actions()

__all__ = ["ACTIONS", "Action", "ActionConfig", "StepContext", "action_names", "actions_list", "get_action",
           "load_actions", "register"]
