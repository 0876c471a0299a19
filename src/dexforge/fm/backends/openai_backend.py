"""Any OpenAI-compatible chat-completions server (OpenAI, vLLM, Ollama, LM Studio) via the ``openai`` SDK."""

from __future__ import annotations

import os

from dexforge.errors import MissingExtraError
from dexforge.fm.backends._errors import translate
from dexforge.fm.backends.base import BackendOptions, RawReply, feedback_messages
from dexforge.fm.errors import FMResponseError
from dexforge.fm.images import EncodedImage
from dexforge.fm.types import FMRequest


def _sdk():
    try:
        import openai
    except ImportError as exc:
        raise MissingExtraError("openai", "openai") from exc
    return openai


class OpenAIBackend:
    name = "openai"

    def __init__(self, model: str, options: BackendOptions | None = None):
        self.model = model
        self.options = options or BackendOptions()
        sdk = _sdk()
        self.base_url = self.options.base_url or os.environ.get("OPENAI_BASE_URL") or "https://api.openai.com/v1"
        # Local servers (vLLM, Ollama) accept any key; the SDK insists on one, so give it a placeholder.
        key = self.options.api_key or os.environ.get("OPENAI_API_KEY") or "not-needed"
        self._sdk = sdk
        # max_retries=0: dexforge retries itself (bounded, with jitter) so every try is accounted for.
        self._client = sdk.OpenAI(
            api_key=key, base_url=self.base_url, timeout=self.options.timeout_s, max_retries=0
        )

    def build_messages(self, req: FMRequest, images: list[EncodedImage]) -> list[dict]:
        msgs: list[dict] = feedback_messages(req)
        if images:
            last_user = max(i for i, m in enumerate(msgs) if m["role"] == "user")
            text = msgs[last_user]["content"]
            parts: list[dict] = [{"type": "text", "text": text}]
            parts += [{"type": "image_url", "image_url": {"url": im.data_url()}} for im in images]
            msgs[last_user] = {"role": "user", "content": parts}
        return msgs

    def complete(self, req: FMRequest, images: list[EncodedImage]) -> RawReply:
        kwargs: dict = {"model": self.model, "messages": self.build_messages(req, images)}
        if req.temperature is not None:
            kwargs["temperature"] = float(req.temperature)
        if req.max_tokens is not None:
            kwargs["max_tokens"] = int(req.max_tokens)
        try:
            resp = self._client.chat.completions.create(**kwargs)
        except self._sdk.OpenAIError as exc:
            raise translate(
                self._sdk, exc, provider="OpenAI-compatible", base_url=self.base_url, model=self.model,
                key_env="OPENAI_API_KEY",
            ) from exc
        choices = getattr(resp, "choices", None) or []
        text = choices[0].message.content if choices and choices[0].message is not None else None
        if not text:
            reason = choices[0].finish_reason if choices else "no choices"
            raise FMResponseError(
                f"{self.base_url} returned an empty answer for prompt '{req.prompt_id}' (finish_reason={reason})"
            )
        u = getattr(resp, "usage", None)
        usage = {
            "prompt_tokens": int(getattr(u, "prompt_tokens", 0) or 0),
            "completion_tokens": int(getattr(u, "completion_tokens", 0) or 0),
        }
        return RawReply(text=text, usage=usage, model=str(getattr(resp, "model", "") or self.model))
