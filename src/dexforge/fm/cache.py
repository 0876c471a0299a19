"""On-disk answer cache (sqlite): the same request to the same model is paid for once.

Location: ``cache_dir`` argument, else ``$DEXFORGE_CACHE``, else ``~/.cache/dexforge``; file ``fm.sqlite``.
Safe for several processes (WAL journal, busy timeout); one short-lived connection per operation.
"""

from __future__ import annotations

import json
import os
import sqlite3
import time
from pathlib import Path
from typing import Any

_SCHEMA = """
CREATE TABLE IF NOT EXISTS fm_cache (
    key TEXT PRIMARY KEY,
    backend TEXT NOT NULL,
    model TEXT NOT NULL,
    prompt_id TEXT NOT NULL,
    reply TEXT NOT NULL,
    usage TEXT NOT NULL,
    latency_s REAL NOT NULL,
    created REAL NOT NULL
)
"""


def default_cache_dir() -> Path:
    env = os.environ.get("DEXFORGE_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "dexforge"


class FMCache:
    """Key -> reply store."""

    def __init__(self, cache_dir: str | os.PathLike | None = None):
        self.path = Path(cache_dir).expanduser() if cache_dir else default_cache_dir()
        self.path = self.path / "fm.sqlite" if self.path.suffix != ".sqlite" else self.path
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self._connect() as con:
            con.execute("PRAGMA journal_mode=WAL")
            con.execute(_SCHEMA)

    def _connect(self) -> sqlite3.Connection:
        return sqlite3.connect(self.path, timeout=30.0)

    def get(self, key: str) -> dict[str, Any] | None:
        con = self._connect()
        try:
            row = con.execute(
                "SELECT reply, usage, model, latency_s FROM fm_cache WHERE key = ?", (key,)
            ).fetchone()
        finally:
            con.close()
        if row is None:
            return None
        return {"text": row[0], "usage": json.loads(row[1]), "model": row[2], "latency_s": row[3]}

    def put(
        self, key: str, *, backend: str, model: str, prompt_id: str, text: str, usage: dict, latency_s: float
    ) -> None:
        con = self._connect()
        try:
            with con:
                con.execute(
                    "INSERT OR REPLACE INTO fm_cache VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                    (key, backend, model, prompt_id, text, json.dumps(usage), float(latency_s), time.time()),
                )
        finally:
            con.close()

    def merge_from(self, other: str | os.PathLike) -> int:
        """Copy the entries of another cache file that this one lacks (a worker's per-task cache); returns how
        many were added. Existing keys are kept: a cached answer is never replaced by a later one."""
        con = self._connect()
        try:
            before = int(con.execute("SELECT COUNT(*) FROM fm_cache").fetchone()[0])
            con.execute("ATTACH DATABASE ? AS other", (str(other),))
            with con:
                con.execute("INSERT OR IGNORE INTO fm_cache SELECT * FROM other.fm_cache")
            con.execute("DETACH DATABASE other")
            return int(con.execute("SELECT COUNT(*) FROM fm_cache").fetchone()[0]) - before
        finally:
            con.close()

    def __len__(self) -> int:
        con = self._connect()
        try:
            return int(con.execute("SELECT COUNT(*) FROM fm_cache").fetchone()[0])
        finally:
            con.close()
