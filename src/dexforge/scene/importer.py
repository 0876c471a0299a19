"""Real-to-sim import: meshes with 4x4 world poses (what a reconstruction / pose-estimation pipeline such as
BundleSDF + FoundationPose writes) -> a scene YAML with every object placed, static ones fixed.

Input: a JSON list of ``{"name", "mesh", "T_world_object", "static"}``; ``mesh`` is relative to the JSON
file; ``T_world_object`` is the 4x4 homogeneous transform from the mesh's own frame to the world. The mesh
importer moves an object's origin to the bottom centre of its bounding box, so the scene pose is
``T_world_object`` applied to that point (rotation unchanged).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from dexforge.errors import ConfigError
from dexforge.scene.config import NAME_RE, SceneConfig
from dexforge.utils.quat import quat_from_mat


def mat_to_quat(R: np.ndarray) -> list[float]:
    """Unit quaternion [w, x, y, z] (w >= 0) of a rotation matrix [3, 3], as a list (``utils.quat``)."""
    return quat_from_mat(R).tolist()


def _pose(T: Any, where: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        M = np.asarray(T, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError("must be a 4x4 list of numbers", where) from None
    if M.shape != (4, 4) or not np.all(np.isfinite(M)):
        raise ConfigError(f"must be a finite 4x4 matrix, got shape {M.shape}", where)
    if not np.allclose(M[3], [0, 0, 0, 1], atol=1e-6):
        raise ConfigError(f"last row must be [0, 0, 0, 1], got {M[3].tolist()}", where)
    R = M[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0:
        raise ConfigError("rotation part is not a proper rotation (orthonormal, det +1); scale belongs in the mesh",
                          where)
    return R, M[:3, 3]


def _bottom_centre(mesh: Path) -> np.ndarray:
    import trimesh

    m = trimesh.load(str(mesh), force="mesh")
    v = np.asarray(m.vertices, dtype=float)
    lo, hi = v.min(0), v.max(0)
    return np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])  # mesh_import's origin convention


def import_objects(items_path: str | os.PathLike, *, robot: str = "franka_gripper", name: str | None = None,
                   instruction: str = "", out_dir: str | os.PathLike | None = None) -> SceneConfig:
    """A :class:`SceneConfig` from the JSON at ``items_path``; mesh paths are written relative to ``out_dir``
    (the YAML's folder; default the JSON's)."""
    src = Path(items_path)
    try:
        items = json.loads(src.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read {src}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{src}: invalid JSON at line {exc.lineno}: {exc.msg}") from None
    if not isinstance(items, list) or not items:
        raise ConfigError(f"{src}: must be a non-empty JSON list of {{name, mesh, T_world_object, static}}")
    base = Path(out_dir) if out_dir is not None else src.parent
    objects, seen = [], set()
    for i, it in enumerate(items):
        where = f"[{i}]"
        if not isinstance(it, dict):
            raise ConfigError("must be an object {name, mesh, T_world_object, static}", where)
        for key in ("name", "mesh", "T_world_object"):
            if key not in it:
                raise ConfigError("missing", f"{where}.{key}")
        nm = str(it["name"])
        if not NAME_RE.match(nm):
            raise ConfigError("must start with a letter or underscore and contain letters, digits, underscores",
                              f"{where}.name")
        if nm in seen:
            raise ConfigError(f"duplicate name '{nm}'", f"{where}.name")
        seen.add(nm)
        mesh = (src.parent / str(it["mesh"])).resolve()
        if not mesh.is_file():
            raise ConfigError(f"mesh file not found: {mesh}", f"{where}.mesh")
        static = it.get("static", False)
        if not isinstance(static, bool):
            raise ConfigError(f"must be true or false, got {static!r}", f"{where}.static")
        R, t = _pose(it["T_world_object"], f"{where}.T_world_object")
        pos = R @ _bottom_centre(mesh) + t
        objects.append({"name": nm, "asset": "mesh", "mesh": os.path.relpath(mesh, base.resolve()),
                        "pos": pos.tolist(), "quat": mat_to_quat(R), "fixed": static})
    return SceneConfig.model_validate({"name": name or src.stem, "instruction": instruction,
                                       "robot": {"name": robot}, "objects": objects})


def import_scene(items_path: str | os.PathLike, out_yaml: str | os.PathLike, **kwargs) -> Path:
    """Write the imported scene YAML to ``out_yaml`` (atomic) and return its path."""
    from dexforge.scene.io import save_scene

    out = Path(out_yaml)
    cfg = import_objects(items_path, out_dir=out.parent, **kwargs)
    out.parent.mkdir(parents=True, exist_ok=True)
    return save_scene(cfg, out)


__all__ = ["import_objects", "import_scene", "mat_to_quat"]
