"""Answers only from a recorded cassette; anything not recorded is an error naming the request."""

from __future__ import annotations

import os
from pathlib import Path

from dexforge.fm.backends.base import RawReply
from dexforge.fm.cassette import load_cassette
from dexforge.fm.errors import ReplayMissError
from dexforge.fm.images import EncodedImage
from dexforge.fm.types import FMRequest


class ReplayBackend:
    name = "replay"

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.entries = load_cassette(self.path)
        self.model = f"replay:{self.path.name}"

    def lookup(self, req: FMRequest, request_hash: str) -> RawReply:
        entry = self.entries.get(request_hash)
        if entry is None:
            same_prompt = sum(1 for e in self.entries.values() if e.get("prompt_id") == req.prompt_id)
            raise ReplayMissError(
                f"replay cassette {self.path} has no answer for prompt '{req.prompt_id}' "
                f"(request {request_hash[:16]}, attempt {req.attempt}, sample {req.sample}); it holds "
                f"{len(self.entries)} exchange(s), {same_prompt} for this prompt. The inputs changed since "
                f"recording: re-record with --record {self.path} and a live backend",
                prompt_id=req.prompt_id,
                request_hash=request_hash,
            )
        return RawReply(text=entry["reply"], usage=dict(entry.get("usage") or {}), model=entry.get("model", ""))

    def complete(self, req: FMRequest, images: list[EncodedImage]) -> RawReply:  # pragma: no cover
        raise AssertionError("the client calls ReplayBackend.lookup with the request hash")
