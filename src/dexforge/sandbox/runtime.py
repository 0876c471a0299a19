"""Executing validated code: guarded module proxies, restricted builtins, compiled callables.

Static validation is the main guard; this layer repeats the attribute rules at run time (for
``getattr``/``hasattr`` with computed names) and hides everything a module exposes that is itself a
module outside the allow-list (``numpy.lib``, ``torch.utils``...), so attribute walks cannot reach
``os`` or the importer.
"""

from __future__ import annotations

import builtins
import dis
import importlib
import logging
import sys
import types
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from dexforge.sandbox.errors import SandboxRejection
from dexforge.sandbox.policy import DEFAULT_ALLOWED, MAX_RANGE, attr_refusal
from dexforge.sandbox.validate import FILENAME, validate_source

log = logging.getLogger("dexforge.sandbox.generated")


class SafeModule:
    """Read-only view of an allowed module."""

    __slots__ = ("_SafeModule__mod", "_SafeModule__allowed")

    def __init__(self, mod: types.ModuleType, allowed: frozenset[str]):
        object.__setattr__(self, "_SafeModule__mod", mod)
        object.__setattr__(self, "_SafeModule__allowed", allowed)

    def __getattr__(self, name: str) -> Any:
        mod = object.__getattribute__(self, "_SafeModule__mod")
        allowed = object.__getattribute__(self, "_SafeModule__allowed")
        why = attr_refusal(name) or (f"private attribute '{name}' is not allowed" if name.startswith("_") else None)
        if why:
            raise AttributeError(f"{mod.__name__}.{name}: {why}")
        value = getattr(mod, name)
        if isinstance(value, types.ModuleType):
            full = f"{mod.__name__}.{name}"
            if value.__name__ not in allowed and full not in allowed:
                raise AttributeError(f"module '{full}' is not available to generated code")
            return SafeModule(value, allowed)
        return value

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("modules are read-only in generated code")

    def __delattr__(self, name: str) -> None:
        raise AttributeError("modules are read-only in generated code")

    def __repr__(self) -> str:
        return f"<module {object.__getattribute__(self, '_SafeModule__mod').__name__!r} (sandboxed)>"


def _safe_getattr(obj: Any, name: str, *default: Any) -> Any:
    if not isinstance(name, str):
        raise TypeError("attribute name must be a string")
    why = attr_refusal(name) or (f"private attribute '{name}' is not allowed" if name.startswith("_") else None)
    if why:
        raise AttributeError(why)
    return getattr(obj, name, *default)


def _safe_hasattr(obj: Any, name: str) -> bool:
    try:
        _safe_getattr(obj, name)
        return True
    except AttributeError:
        return False


def _safe_range(*args: int) -> range:
    r = range(*args)
    if len(r) > MAX_RANGE:
        raise ValueError(f"range of {len(r)} elements exceeds the sandbox limit of {MAX_RANGE}")
    return r


def _safe_iter(obj: Any) -> Any:
    return iter(obj)


def _safe_print(*args: Any, **kwargs: Any) -> None:
    log.debug(" ".join(str(a) for a in args))


_PLAIN_BUILTINS = (
    "abs", "all", "any", "bool", "callable", "chr", "complex", "dict", "divmod", "enumerate", "filter",
    "float", "frozenset", "hash", "int", "isinstance", "len", "list", "map", "max", "min", "next", "ord",
    "pow", "repr", "reversed", "round", "set", "slice", "sorted", "str", "sum", "tuple", "zip", "bin", "hex",
    "oct", "ascii", "bytes", "issubclass",
    "True", "False", "None", "Ellipsis", "NotImplemented",
    "ArithmeticError", "AssertionError", "AttributeError", "Exception", "FloatingPointError", "IndexError",
    "KeyError", "LookupError", "NotImplementedError", "OverflowError", "RuntimeError", "StopIteration",
    "TypeError", "ValueError", "ZeroDivisionError",
)


_MARK = "__dexforge_sandbox__"
_IMPORT_NAME = dis.opmap["IMPORT_NAME"]


def make_importer(allowed: frozenset[str]) -> Callable[..., Any]:
    """``__import__`` for generated code.

    An ``import`` statement in generated code (the calling frame is generated code executing
    IMPORT_NAME) gets the allow-list and a :class:`SafeModule`. C code called from generated code (numpy
    importing its own internals lazily) reaches this function too, because C-level imports use the
    builtins of the innermost Python frame; those get the real module, which never reaches the code.
    """

    def _import(name: str, globals=None, locals=None, fromlist=(), level: int = 0):  # noqa: A002
        caller = sys._getframe(1)
        statement = caller.f_globals.get(_MARK) is True and caller.f_code.co_code[caller.f_lasti] == _IMPORT_NAME
        if not statement:
            return builtins.__import__(name, globals, locals, fromlist, level)
        if level:
            raise ImportError("relative imports are not allowed")
        if name not in allowed:
            raise ImportError(f"import of '{name}' is not allowed")
        mod = importlib.import_module(name)
        if fromlist:
            return SafeModule(mod, allowed)
        top = name.split(".", 1)[0]
        return SafeModule(importlib.import_module(top), allowed)

    return _import


def safe_builtins(allowed: frozenset[str]) -> dict[str, Any]:
    b: dict[str, Any] = {n: getattr(builtins, n) for n in _PLAIN_BUILTINS}
    b.update(
        getattr=_safe_getattr, hasattr=_safe_hasattr, range=_safe_range, iter=_safe_iter, print=_safe_print,
        __import__=make_importer(allowed),
    )
    return b


# Module aliases pre-bound for code that forgets its imports (only those that are allowed).
_PRELUDE = {"np": "numpy", "numpy": "numpy", "math": "math", "torch": "torch", "F": "torch.nn.functional"}


def _referenced_names(tree) -> set[str]:
    import ast

    return {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}


def make_globals(tree, allowed: frozenset[str]) -> dict[str, Any]:
    g: dict[str, Any] = {"__builtins__": safe_builtins(allowed), "__name__": "generated", _MARK: True}
    used = _referenced_names(tree)
    for alias, modname in _PRELUDE.items():
        if alias in used and modname in allowed:
            try:
                g[alias] = SafeModule(importlib.import_module(modname), allowed)
            except ImportError:  # pragma: no cover - torch missing
                pass
    return g


def load_functions(
    code: str,
    names: Sequence[str] | Mapping[str, int],
    *,
    allowed_modules: Iterable[str] = DEFAULT_ALLOWED,
) -> dict[str, Callable[..., Any]]:
    """Validate ``code``, run its module body in restricted globals, return the named callables.

    Runs in this process (fast, for the hot loop): static validation is the guard here; use
    :func:`dexforge.sandbox.trial_run` first to exercise the code under resource limits.
    """
    allowed = frozenset(allowed_modules)
    tree = validate_source(code, required=names, allowed_modules=allowed)
    g = make_globals(tree, allowed)
    try:
        exec(compile(tree, FILENAME, "exec"), g)  # noqa: S102 - validated, restricted globals
    except SandboxRejection:
        raise
    except Exception as exc:
        raise SandboxRejection(f"module body failed: {type(exc).__name__}: {exc}", stage="load") from None
    out = {}
    for n in names:
        fn = g.get(n)
        if not callable(fn):
            raise SandboxRejection(f"'{n}' is not a function after running the code", stage="load")
        out[n] = fn
    return out
