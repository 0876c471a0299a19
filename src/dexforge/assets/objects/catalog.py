"""Imports every module that registers objects. Add new modules here."""

from dexforge.assets.objects import articulated, everyday, mesh_import, primitives  # noqa: F401
