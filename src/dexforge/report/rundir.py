"""The run-directory contract: ``config.yaml``, ``transcript.jsonl``, artifacts, ``metrics.json``,
``report.html``. Every write is atomic; metrics merge so resumed runs keep what was already written."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import yaml

from dexforge.utils.io import atomic_write_json, atomic_write_text


class RunDir:
    """A results directory. ``RunDir(out).write_config({...})`` etc."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)

    @property
    def transcript(self) -> Path:
        return self.path / "transcript.jsonl"

    @property
    def metrics_path(self) -> Path:
        return self.path / "metrics.json"

    def write_config(self, config: dict[str, Any]) -> Path:
        return atomic_write_text(self.path / "config.yaml", yaml.safe_dump(config, sort_keys=False))

    def read_metrics(self) -> dict[str, Any]:
        if self.metrics_path.is_file():
            return json.loads(self.metrics_path.read_text())
        return {}

    def update_metrics(self, **metrics: Any) -> dict[str, Any]:
        """Merge ``metrics`` into ``metrics.json`` (atomic)."""
        merged = self.read_metrics()
        merged.update(metrics)
        atomic_write_json(self.metrics_path, merged)
        return merged

    def touch_transcript(self) -> Path:
        self.transcript.touch(exist_ok=True)
        return self.transcript
