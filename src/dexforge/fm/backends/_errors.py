"""Map SDK exceptions (openai / anthropic share the same shapes) to dexforge's typed errors."""

from __future__ import annotations

from dexforge.fm.errors import (
    FMAuthError,
    FMConnectionError,
    FMError,
    FMRateLimitError,
    FMTimeoutError,
    FMTransientError,
)

TRANSIENT_STATUS = {408, 409, 429}


def _retry_after(exc) -> float | None:
    resp = getattr(exc, "response", None)
    headers = getattr(resp, "headers", None)
    if not headers:
        return None
    for key in ("retry-after-ms", "retry-after"):
        v = headers.get(key)
        if v is None:
            continue
        try:
            return float(v) / (1000.0 if key.endswith("ms") else 1.0)
        except ValueError:
            return None
    return None


def translate(sdk, exc: Exception, *, provider: str, base_url: str, model: str, key_env: str) -> Exception:
    """Return the dexforge error to raise for an SDK exception (or ``exc`` itself if unknown)."""
    where = f"{provider} server at {base_url}"
    if isinstance(exc, sdk.APITimeoutError):
        return FMTimeoutError(f"{where} did not answer in time (model {model})")
    if isinstance(exc, sdk.APIConnectionError):
        return FMConnectionError(
            f"cannot reach the {where}: {exc}. Check the URL (OPENAI_BASE_URL / ANTHROPIC_BASE_URL) and that "
            "the server is running"
        )
    if isinstance(exc, sdk.APIStatusError):
        status = int(getattr(exc, "status_code", 0) or 0)
        msg = _short(exc)
        if status in (401, 403):
            return FMAuthError(
                f"{where} refused the credentials (HTTP {status}: {msg}). Set a valid {key_env} for model {model}"
            )
        if status == 429:
            return FMRateLimitError(f"{where} rate-limited the request (HTTP 429: {msg})", status=429,
                                    retry_after=_retry_after(exc))
        if status >= 500 or status in TRANSIENT_STATUS:
            return FMTransientError(f"{where} failed (HTTP {status}: {msg})", status=status,
                                    retry_after=_retry_after(exc))
        if status == 404:
            return FMError(f"{where}: HTTP 404 ({msg}). Is the model name '{model}' right for this server?")
        return FMError(f"{where} rejected the request (HTTP {status}: {msg})")
    return exc


def _short(exc: Exception, n: int = 300) -> str:
    s = str(getattr(exc, "message", "") or exc)
    return s if len(s) <= n else s[:n] + "..."
