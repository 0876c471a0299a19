"""The run's ``transcript.jsonl``: one line per model exchange, images saved as PNG files beside it."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from dexforge.fm.images import EncodedImage
from dexforge.utils.io import append_jsonl, atomic_write_bytes

IMAGE_DIR = "transcript_images"


class Transcript:
    """Appends exchanges to ``path``; ``path`` may be a directory (then ``<dir>/transcript.jsonl``)."""

    def __init__(self, path: str | os.PathLike):
        p = Path(path)
        if p.suffix != ".jsonl":
            p = p / "transcript.jsonl"
        self.path = p
        self.image_dir = p.parent / IMAGE_DIR

    def save_images(self, images: list[EncodedImage]) -> list[str]:
        rels = []
        for im in images:
            name = f"{im.sha256[:20]}.png"
            target = self.image_dir / name
            if not target.exists():
                atomic_write_bytes(target, im.png)
            rels.append(f"{IMAGE_DIR}/{name}")
        return rels

    def append(self, entry: dict[str, Any], images: list[EncodedImage] = ()) -> None:
        row = {"time": time.time(), **entry, "images": self.save_images(list(images))}
        append_jsonl(self.path, row)
