"""Typed exceptions. Every message says what to do next."""

from __future__ import annotations


class DexforgeError(Exception):
    """Base class of every error dexforge raises on purpose."""


class ConfigError(DexforgeError):
    """A user-supplied config is invalid. ``path`` names the field (``objects[2].scale``) or file:line."""

    def __init__(self, message: str, path: str | None = None):
        self.path = path
        super().__init__(f"{path}: {message}" if path else message)


class AssetError(DexforgeError):
    """An unknown robot/object id, or an asset that cannot be built."""


class RenderError(DexforgeError):
    """No offscreen OpenGL backend works, or a camera is unknown."""


class MissingExtraError(DexforgeError, ImportError):
    """An optional dependency is missing; the message holds the exact pip command."""

    def __init__(self, module: str, extra: str):
        super().__init__(
            f"the optional dependency '{module}' is not installed; install it with: pip install 'dexforge[{extra}]'"
        )


def require(module: str, extra: str):
    """Import ``module`` or raise :class:`MissingExtraError` naming the extra to install."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingExtraError(module, extra) from exc
