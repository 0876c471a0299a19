"""Canonical JSON hashing for requests (stable across runs, dict orders, numpy vs list)."""

from __future__ import annotations

import hashlib
import json
from typing import Any


def _canon(o: Any) -> Any:
    if isinstance(o, dict):
        return {str(k): _canon(v) for k, v in sorted(o.items(), key=lambda kv: str(kv[0]))}
    if isinstance(o, (list, tuple)):
        return [_canon(v) for v in o]
    if isinstance(o, float):
        return float(repr(o)) if o == o else "nan"
    if isinstance(o, (str, int, bool)) or o is None:
        return o
    if hasattr(o, "tolist"):
        return _canon(o.tolist())
    if hasattr(o, "model_dump"):
        return _canon(o.model_dump())
    return str(o)


def canonical_json(obj: Any) -> str:
    return json.dumps(_canon(obj), sort_keys=True, separators=(",", ":"), ensure_ascii=False)


def digest(obj: Any, n: int = 64) -> str:
    return hashlib.sha256(canonical_json(obj).encode("utf-8")).hexdigest()[:n]
