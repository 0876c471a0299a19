"""Bounded retries with exponential backoff and full jitter for transient model-server failures."""

from __future__ import annotations

import logging
import random
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

from dexforge.fm.errors import FMTransientError

log = logging.getLogger(__name__)
T = TypeVar("T")


@dataclass(frozen=True)
class RetryPolicy:
    """How a backend call is retried on timeouts, HTTP 429 and 5xx (nothing else is retried)."""

    max_retries: int = 4
    """Retries after the first try (so at most ``max_retries + 1`` calls)."""
    base_delay_s: float = 0.5
    """First backoff; doubles each retry."""
    max_delay_s: float = 20.0
    """Cap on one backoff (also caps a server's Retry-After)."""
    jitter: float = 1.0
    """Fraction of the delay drawn at random (1.0 = full jitter: uniform in [0, delay])."""

    def delay(self, retry_index: int, retry_after: float | None = None, rng: random.Random | None = None) -> float:
        d = min(self.max_delay_s, self.base_delay_s * (2**retry_index))
        rng = rng or random
        d = d * (1.0 - self.jitter) + rng.uniform(0.0, d * self.jitter)
        if retry_after is not None:
            d = max(d, min(float(retry_after), self.max_delay_s))
        return d


def call_with_retry(
    fn: Callable[[], T],
    policy: RetryPolicy,
    *,
    what: str = "model call",
    sleep: Callable[[float], None] = time.sleep,
    on_retry: Callable[[int, FMTransientError, float], None] | None = None,
) -> T:
    """Call ``fn``; on :class:`FMTransientError` back off and retry, at most ``policy.max_retries`` times."""
    for i in range(policy.max_retries + 1):
        try:
            return fn()
        except FMTransientError as exc:
            if i >= policy.max_retries:
                raise type(exc)(
                    f"{what} failed after {i + 1} tries: {exc}", status=exc.status, retry_after=exc.retry_after
                ) from exc
            d = policy.delay(i, exc.retry_after)
            log.warning("%s: %s; retrying in %.2fs (%d/%d)", what, exc, d, i + 1, policy.max_retries)
            if on_retry is not None:
                on_retry(i, exc, d)
            sleep(d)
    raise AssertionError("unreachable")  # pragma: no cover
