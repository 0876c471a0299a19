"""The ``dexforge`` command. Every module ``dexforge.cli.<verb>`` that defines ``register(app)`` is
discovered and adds its commands, so a new verb needs no edit here."""

from __future__ import annotations

import importlib
import os
import pkgutil
import sys

import typer

app = typer.Typer(
    name="dexforge",
    help="Foundation-model-guided dexterous manipulation in MuJoCo (offline-first).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _discover() -> None:
    import dexforge.cli as pkg

    for mod in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda m: m.name):
        if mod.name.startswith("_"):
            continue
        module = importlib.import_module(f"dexforge.cli.{mod.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(app)


_discover()


def main() -> None:
    """Console-script entry point: typed dexforge errors become one clear line and exit code 1."""
    from dexforge.errors import DexforgeError

    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        app()
    except DexforgeError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(1)
