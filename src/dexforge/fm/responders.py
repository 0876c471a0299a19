"""Offline answers: the heuristic backend dispatches on prompt id to a responder function.

A responder lives next to the prompt's owner (``dexforge.tasks.responders`` answers ``task_propose``...)
and registers itself with :func:`register_responder`. Responder modules are discovered, not listed: every
``dexforge/<package>/responders.py`` on disk (plus ``dexforge.fm.builtin_responders``) is imported lazily the
first time the heuristic backend needs a responder, so a package adds its responders by adding that file.
Extra modules: ``DEXFORGE_RESPONDER_MODULES=pkg.mod,pkg.other``; an extra module that does not exist is
skipped, any other import error is raised.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from pathlib import Path

from dexforge.fm.errors import NoResponderError
from dexforge.fm.types import FMRequest
from dexforge.registry import Registry

Responder = Callable[[FMRequest], str]

BUILTIN_RESPONDERS = "dexforge.fm.builtin_responders"


def discover_responder_modules() -> list[str]:
    """``dexforge.<package>.responders`` for every package directory holding a ``responders.py`` (sorted)."""
    root = Path(__file__).resolve().parent.parent  # src/dexforge
    found = sorted(f"dexforge.{p.parent.name}.responders" for p in root.glob("*/responders.py")
                   if (p.parent / "__init__.py").is_file() and p.parent.name != "fm")
    return [BUILTIN_RESPONDERS, *found]


RESPONDER_MODULES: list[str] = discover_responder_modules()
"""The responder modules found at import time (each exists on disk)."""

RESPONDERS: Registry[Responder] = Registry("responder", error=NoResponderError)
_loaded: set[str] = set()


def register_responder(prompt_id: str) -> Callable[[Responder], Responder]:
    """Decorator: ``@register_responder("task_propose") def answer(req: FMRequest) -> str``.

    Re-registering the same function (a module imported twice) is fine; a different function for an
    id that already has one is an error.
    """

    def wrap(fn: Responder) -> Responder:
        if prompt_id in RESPONDERS:
            old = RESPONDERS.get(prompt_id)
            same = (getattr(old, "__module__", None), getattr(old, "__qualname__", None)) == (
                fn.__module__,
                fn.__qualname__,
            )
            if not same:
                raise ValueError(
                    f"prompt '{prompt_id}' already has a responder ({old.__module__}.{old.__qualname__})"
                )
        RESPONDERS.register(prompt_id, fn, overwrite=True)
        return fn

    return wrap


def responder_modules() -> list[str]:
    mods = discover_responder_modules()
    extra = [m.strip() for m in os.environ.get("DEXFORGE_RESPONDER_MODULES", "").split(",") if m.strip()]
    return mods + [m for m in extra if m not in mods]


def _is_missing_module(exc: ModuleNotFoundError, module: str) -> bool:
    """True when ``exc`` says ``module`` itself (or one of its parent packages) does not exist."""
    name = exc.name or ""
    return bool(name) and (module == name or module.startswith(name + ".")) and name.startswith("dexforge")


def load_responders() -> list[str]:
    """Import every known responder module once; returns the ones that exist."""
    found = []
    for mod in responder_modules():
        if mod in _loaded:
            found.append(mod)
            continue
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if _is_missing_module(exc, mod):
                continue
            raise
        _loaded.add(mod)
        found.append(mod)
    return found


def get_responder(prompt_id: str) -> Responder:
    if prompt_id not in RESPONDERS:
        loaded = load_responders()
        if prompt_id not in RESPONDERS:
            raise NoResponderError(
                f"the offline 'heuristic' backend has no responder for prompt '{prompt_id}'. The package that "
                f"owns this prompt must register one with @dexforge.fm.register_responder('{prompt_id}') in "
                f"one of the responder modules (loaded: {', '.join(loaded) or 'none'}); or run with a real "
                f"model: --llm openai:<model> / anthropic:<model>"
            )
    return RESPONDERS.get(prompt_id)
