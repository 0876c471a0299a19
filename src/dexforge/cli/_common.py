"""Shared CLI helpers: JSON output and error exits."""

from __future__ import annotations

import json
import sys
from typing import Any

import typer


def echo_json(obj: Any) -> None:
    from dexforge.utils.io import _json_default

    sys.stdout.write(json.dumps(obj, indent=2, default=_json_default) + "\n")
    sys.stdout.flush()


def fail(message: str, code: int = 1) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)
