"""Imports every module that registers objects. Add new modules here."""

from dexforge.assets.objects import everyday, primitives  # noqa: F401
