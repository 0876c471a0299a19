"""Cassettes: JSONL files of recorded exchanges (``--record``), answered back by ``replay:<file>``.

One line per exchange: ``request_hash`` (backend-independent: prompt id, messages, image hashes,
temperature, attempt, sample, context), the prompt id, the messages, the reply, usage and the model.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from dexforge.fm.errors import FMConfigError
from dexforge.utils.io import append_jsonl


class CassetteWriter:
    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)

    def write(self, entry: dict[str, Any]) -> None:
        append_jsonl(self.path, entry)


def load_cassette(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """request_hash -> entry (a later line for the same hash wins)."""
    path = Path(path)
    if not path.is_file():
        raise FMConfigError(f"replay cassette not found: {path} (record one with --record {path})")
    out: dict[str, dict[str, Any]] = {}
    with open(path, encoding="utf-8") as f:
        for lineno, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            try:
                entry = json.loads(line)
                out[str(entry["request_hash"])] = entry
            except (json.JSONDecodeError, KeyError, TypeError) as exc:
                raise FMConfigError(f"{path}:{lineno}: not a cassette line ({exc})") from None
    return out
