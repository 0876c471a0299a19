"""Rough cost estimates (USD per million tokens). Prices change: treat totals as estimates.

Override for any model with ``DEXFORGE_LLM_PRICE="<input>,<output>"`` (USD per 1M tokens).
Unknown models report ``cost_usd: null`` (tokens are still counted).
"""

from __future__ import annotations

import os

# (input, output) USD per 1M tokens, list prices at the time of writing; prefix match, longest first.
PRICES: dict[str, tuple[float, float]] = {
    "gpt-4o-mini": (0.15, 0.60),
    "gpt-4o": (2.50, 10.00),
    "gpt-4.1-mini": (0.40, 1.60),
    "gpt-4.1": (2.00, 8.00),
    "o4-mini": (1.10, 4.40),
    "claude-3-5-sonnet": (3.00, 15.00),
    "claude-sonnet-4": (3.00, 15.00),
    "claude-3-5-haiku": (0.80, 4.00),
    "claude-opus-4": (15.00, 75.00),
}
FREE_BACKENDS = ("heuristic", "replay")


def price_for(backend: str, model: str) -> tuple[float, float] | None:
    if backend in FREE_BACKENDS:
        return (0.0, 0.0)
    env = os.environ.get("DEXFORGE_LLM_PRICE")
    if env:
        try:
            a, b = (float(x) for x in env.split(","))
            return (a, b)
        except ValueError:
            pass
    for prefix in sorted(PRICES, key=len, reverse=True):
        if model.startswith(prefix):
            return PRICES[prefix]
    return None


def cost_usd(backend: str, model: str, usage: dict) -> float | None:
    p = price_for(backend, model)
    if p is None:
        return None
    return (usage.get("prompt_tokens", 0) * p[0] + usage.get("completion_tokens", 0) * p[1]) / 1e6
