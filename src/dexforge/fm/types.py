"""The two records every backend speaks: the request it gets and the reply it gives."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class FMRequest:
    """One question to a model, after the prompt template has been rendered."""

    prompt_id: str
    """Id of the prompt template (``dexforge.fm.PROMPTS``); the heuristic backend dispatches on it."""
    variables: dict[str, Any]
    """The values the template's placeholders were filled with (what a responder reads first)."""
    messages: list[dict[str, str]]
    """Rendered chat messages, ``[{"role": "system"|"user", "content": str}, ...]``."""
    images: list[Any] = field(default_factory=list)
    """Images for vision models: ``np.ndarray`` [H, W, 3] uint8 or file paths (PNG/JPEG)."""
    context: dict[str, Any] | None = None
    """Structured facts for the offline backend (scene dicts, object lists...). Never sent to real models."""
    temperature: float | None = None
    """Sampling temperature; ``None`` means the template's default."""
    attempt: int = 0
    """0 for a first ask, 1.. for re-asks after a failed parse/validation."""
    feedback: str | None = None
    """Error text from the previous failed attempt (what the model is asked to fix)."""
    sample: int = 0
    """Index of an independent sample of the same question (e.g. 3 scene configs per proposal)."""
    max_tokens: int | None = None
    """Cap on the answer length; ``None`` leaves the backend's default."""


@dataclass
class Reply:
    """A model answer with its accounting."""

    text: str
    """The raw answer text."""
    usage: dict[str, int] = field(default_factory=lambda: {"prompt_tokens": 0, "completion_tokens": 0})
    """Token counts reported by the backend (``prompt_tokens``, ``completion_tokens``)."""
    cached: bool = False
    """True when the answer came from the on-disk cache (no call was made)."""
    latency_s: float = 0.0
    """Wall time of the backend call (of the original call, for a cache hit: 0)."""
    model: str = ""
    """The model that answered, as the backend reports it."""
    backend: str = ""
    """Backend name: heuristic, openai, anthropic, replay."""
    prompt_id: str = ""
    """Prompt template id of the request."""
    request_hash: str = ""
    """Backend-independent hash of the request (the key in replay cassettes)."""
