"""What every backend implements, and the options they share."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Protocol

from dexforge.fm.images import EncodedImage
from dexforge.fm.types import FMRequest


@dataclass(frozen=True)
class BackendOptions:
    """Connection options of the networked backends (defaults from the environment)."""

    timeout_s: float = field(default_factory=lambda: float(os.environ.get("DEXFORGE_LLM_TIMEOUT", "120")))
    """Per-request timeout (``DEXFORGE_LLM_TIMEOUT``); a timeout is retried like a 5xx."""
    max_tokens: int = field(default_factory=lambda: int(os.environ.get("DEXFORGE_LLM_MAX_TOKENS", "4096")))
    """Answer-length cap sent to servers that require one (Anthropic) or when a request sets none."""
    base_url: str | None = None
    """Server URL; ``None`` reads ``OPENAI_BASE_URL`` / ``ANTHROPIC_BASE_URL`` (the SDK defaults)."""
    api_key: str | None = None
    """API key; ``None`` reads ``OPENAI_API_KEY`` / ``ANTHROPIC_API_KEY``."""


@dataclass
class RawReply:
    """What a backend returns before the client adds accounting."""

    text: str
    usage: dict[str, int]
    model: str


class Backend(Protocol):
    name: str
    model: str

    def complete(self, req: FMRequest, images: list[EncodedImage]) -> RawReply: ...


def approx_tokens(text: str) -> int:
    """~4 characters per token; used where a backend reports no usage (heuristic)."""
    return max(1, (len(text) + 3) // 4) if text else 0


def feedback_messages(req: FMRequest) -> list[dict[str, str]]:
    """The rendered messages, with the re-ask feedback folded into the last user message."""
    msgs = [dict(m) for m in req.messages]
    if req.feedback:
        note = (
            "\n\n---\nYour previous answer could not be used:\n"
            f"{req.feedback}\n---\nAnswer again, fixing the problem, in the required format."
        )
        for m in reversed(msgs):
            if m["role"] == "user":
                m["content"] = m["content"] + note
                break
    return msgs
