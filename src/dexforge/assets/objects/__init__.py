"""Object registry. Modules in this package register their objects on import."""

from __future__ import annotations

from dexforge.assets.objects.base import Activation, BuildRequest, JointInfo, ObjectAsset, ObjectInfo
from dexforge.registry import Registry

OBJECTS: Registry[ObjectAsset] = Registry("object")


def get_object(object_id: str) -> ObjectAsset:
    return OBJECTS.get(object_id)


def _load_builtin() -> None:
    from dexforge.assets.objects import (
        catalog,  # noqa: F401
        codex_targets,  # noqa: F401
        iker_assets,  # noqa: F401
    )


_load_builtin()

from dexforge.assets.objects.functional import is_activated  # noqa: E402
from dexforge.assets.objects.mesh_import import build_mesh_object  # noqa: E402

__all__ = [
    "OBJECTS", "Activation", "BuildRequest", "JointInfo", "ObjectAsset", "ObjectInfo", "build_mesh_object",
    "get_object", "is_activated",
]
