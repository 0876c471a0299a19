"""Responders for the prompts the fm layer itself owns (``ping``)."""

from __future__ import annotations

from dexforge.fm.responders import register_responder
from dexforge.fm.types import FMRequest


@register_responder("ping")
def answer_ping(req: FMRequest) -> str:
    """``ping`` asks for the word ``pong`` followed by the nonce; answer exactly that."""
    nonce = str(req.variables.get("nonce", "")).strip()
    return f"pong {nonce}".strip()
