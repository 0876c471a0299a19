"""Anthropic's Messages API via the official ``anthropic`` SDK."""

from __future__ import annotations

import inspect
import os

from dexforge.errors import MissingExtraError
from dexforge.fm.backends._errors import translate
from dexforge.fm.backends.base import BackendOptions, RawReply, feedback_messages
from dexforge.fm.errors import FMResponseError
from dexforge.fm.images import EncodedImage
from dexforge.fm.types import FMRequest

MAX_TEMPERATURE = 1.0  # the Messages API accepts [0, 1]; higher template defaults (1.2) are clamped


def _sdk():
    try:
        import anthropic
    except ImportError as exc:
        raise MissingExtraError("anthropic", "anthropic") from exc
    return anthropic


class AnthropicBackend:
    name = "anthropic"

    def __init__(self, model: str, options: BackendOptions | None = None):
        self.model = model
        self.options = options or BackendOptions()
        sdk = _sdk()
        self._sdk = sdk
        self._temp_ok: bool | None = None
        self.base_url = self.options.base_url or os.environ.get("ANTHROPIC_BASE_URL") or "https://api.anthropic.com"
        key = self.options.api_key or os.environ.get("ANTHROPIC_API_KEY") or "not-set"
        self._client = sdk.Anthropic(
            api_key=key, base_url=self.base_url, timeout=self.options.timeout_s, max_retries=0
        )

    def build_request(self, req: FMRequest, images: list[EncodedImage]) -> dict:
        msgs = feedback_messages(req)
        system = "\n\n".join(m["content"] for m in msgs if m["role"] == "system")
        turns: list[dict] = []
        for m in msgs:
            if m["role"] == "system":
                continue
            turns.append({"role": m["role"], "content": [{"type": "text", "text": m["content"]}]})
        if images:
            last_user = max(i for i, t in enumerate(turns) if t["role"] == "user")
            imgs = [
                {"type": "image", "source": {"type": "base64", "media_type": "image/png", "data": im.b64()}}
                for im in images
            ]
            turns[last_user]["content"] = imgs + turns[last_user]["content"]
        out: dict = {
            "model": self.model,
            "messages": turns,
            "max_tokens": int(req.max_tokens or self.options.max_tokens),
        }
        if system:
            out["system"] = system
        if req.temperature is not None and self._accepts_temperature():
            out["temperature"] = min(MAX_TEMPERATURE, max(0.0, float(req.temperature)))
        return out

    def _accepts_temperature(self) -> bool:
        """Recent SDK releases dropped sampling parameters from ``messages.create``; send it only if accepted."""
        if self._temp_ok is None:
            try:
                self._temp_ok = "temperature" in inspect.signature(self._client.messages.create).parameters
            except (TypeError, ValueError):  # pragma: no cover
                self._temp_ok = False
        return self._temp_ok

    def complete(self, req: FMRequest, images: list[EncodedImage]) -> RawReply:
        try:
            resp = self._client.messages.create(**self.build_request(req, images))
        except self._sdk.AnthropicError as exc:
            raise translate(
                self._sdk, exc, provider="Anthropic", base_url=self.base_url, model=self.model,
                key_env="ANTHROPIC_API_KEY",
            ) from exc
        text = "".join(getattr(b, "text", "") for b in (resp.content or []) if getattr(b, "type", "") == "text")
        if not text:
            raise FMResponseError(
                f"{self.base_url} returned no text for prompt '{req.prompt_id}' (stop_reason={resp.stop_reason})"
            )
        u = getattr(resp, "usage", None)
        usage = {
            "prompt_tokens": int(getattr(u, "input_tokens", 0) or 0),
            "completion_tokens": int(getattr(u, "output_tokens", 0) or 0),
        }
        return RawReply(text=text, usage=usage, model=str(getattr(resp, "model", "") or self.model))
