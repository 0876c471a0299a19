"""Typed errors of the foundation-model layer. Each message says what to do next."""

from __future__ import annotations

from dexforge.errors import DexforgeError


class FMError(DexforgeError):
    """Base class of foundation-model errors."""


class FMConfigError(FMError):
    """A bad backend spec (``--llm``), a missing model name, or a bad option."""


class FMPromptError(FMError):
    """A prompt template is unknown, malformed, or rendered with missing/unknown variables."""


class NoResponderError(FMError):
    """The offline ``heuristic`` backend has no responder registered for a prompt id."""


class FMResponseError(FMError):
    """A backend answered, but the answer is unusable (empty, not text, refused)."""


class FMTransientError(FMError):
    """A failure worth retrying: timeout, HTTP 429, HTTP 5xx. ``retry_after`` in seconds if the server said."""

    def __init__(self, message: str, *, status: int | None = None, retry_after: float | None = None):
        self.status = status
        self.retry_after = retry_after
        super().__init__(message)


class FMTimeoutError(FMTransientError):
    """The server did not answer within the configured timeout (after all retries, when re-raised)."""


class FMRateLimitError(FMTransientError):
    """HTTP 429: the server asks us to slow down."""


class FMConnectionError(FMError):
    """The server could not be reached at all (wrong URL, server down). Not retried."""


class FMAuthError(FMError):
    """HTTP 401/403: the API key is missing, wrong, or lacks access. Not retried."""


class ReplayMissError(FMError):
    """``replay:`` backend: no recorded exchange matches the request."""

    def __init__(self, message: str, *, prompt_id: str, request_hash: str):
        self.prompt_id = prompt_id
        self.request_hash = request_hash
        super().__init__(message)


class FMParseError(FMError):
    """No usable code/JSON/YAML could be extracted or validated, after all re-asks.

    ``reason`` is the last validation error, ``last_reply`` the last raw model answer.
    """

    def __init__(self, message: str, *, reason: str = "", last_reply: str = "", attempts: int = 0):
        self.reason = reason
        self.last_reply = last_reply
        self.attempts = attempts
        super().__init__(message)
