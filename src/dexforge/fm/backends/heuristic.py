"""The offline default: deterministic answers from responders registered per prompt id."""

from __future__ import annotations

from dexforge.fm.backends.base import RawReply, approx_tokens, feedback_messages
from dexforge.fm.errors import FMResponseError
from dexforge.fm.images import EncodedImage
from dexforge.fm.responders import get_responder
from dexforge.fm.types import FMRequest


class HeuristicBackend:
    name = "heuristic"

    def __init__(self, model: str = "heuristic-v1"):
        self.model = model or "heuristic-v1"

    def complete(self, req: FMRequest, images: list[EncodedImage]) -> RawReply:
        fn = get_responder(req.prompt_id)
        text = fn(req)
        if not isinstance(text, str) or not text.strip():
            raise FMResponseError(
                f"heuristic responder {fn.__module__}.{fn.__qualname__} for prompt '{req.prompt_id}' "
                f"returned {'an empty string' if isinstance(text, str) else type(text).__name__}; "
                "a responder must return non-empty text"
            )
        prompt_chars = sum(len(m["content"]) for m in feedback_messages(req))
        return RawReply(
            text=text,
            usage={"prompt_tokens": approx_tokens("x" * prompt_chars), "completion_tokens": approx_tokens(text)},
            model=self.model,
        )
