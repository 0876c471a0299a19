"""The one error the sandbox raises on purpose."""

from __future__ import annotations

from dexforge.errors import DexforgeError


class SandboxRejection(DexforgeError):
    """Model-written code was refused (static check) or failed its trial run.

    ``reason`` is written to be fed back to the model verbatim; ``lineno`` points into the code if known.
    """

    def __init__(self, reason: str, *, lineno: int | None = None, stage: str = "static"):
        self.reason = reason
        self.lineno = lineno
        self.stage = stage
        super().__init__(reason)
