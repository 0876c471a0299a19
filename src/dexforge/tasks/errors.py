"""Typed errors of task generation."""

from __future__ import annotations

from dexforge.errors import DexforgeError


class TaskGenError(DexforgeError):
    """Task generation failed (no valid proposal, no valid scene candidate...); the message says why."""


class DirectiveError(TaskGenError):
    """A refinement directive is malformed or names something that does not exist.

    ``line`` is the 1-based line of the offending directive (0 when unknown), ``reason`` the short cause.
    """

    def __init__(self, message: str, *, line: int = 0, reason: str = ""):
        self.line = line
        self.reason = reason or message
        super().__init__(message)
