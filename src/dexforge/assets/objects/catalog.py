"""Imports every module that registers objects. Add new modules here."""

from dexforge.assets.objects import articulated, everyday, functional, kitchen, mesh_import, primitives  # noqa: F401
