"""Import a user mesh file (OBJ/STL/PLY/GLB/...) as an object: registry id ``mesh``.

The visual geom is the mesh itself; collision is a convex decomposition computed with CoACD, cached on disk
under ``$DEXFORGE_CACHE/coacd`` (default ``~/.cache/dexforge/coacd``). The cache key is the SHA-256 of the
file bytes plus the decomposition parameters; the decomposition is done once in the file's own units and
scaled afterwards, so rescaling an object never recomputes it. The origin is moved to the centre of the
bottom face of the mesh's bounding box.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import os
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

from dexforge.assets.objects import OBJECTS
from dexforge.assets.objects._procedural import check_scale
from dexforge.assets.objects._spec import G, add_mesh, geom, material, new_spec
from dexforge.assets.objects.base import BuildRequest, ObjectAsset, ObjectInfo
from dexforge.errors import AssetError
from dexforge.utils.io import atomic_write_bytes

MESH_DENSITY = 500.0
"""kg/m^3 assumed for imported meshes (light wood/plastic); override per scene with ``mass``."""
SUPPORTED = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")


@dataclasses.dataclass(frozen=True)
class DecompositionParams:
    """CoACD settings (bounded so a decomposition takes seconds, not minutes)."""

    threshold: float = 0.08
    """Concavity threshold; larger = fewer, coarser hulls."""
    max_convex_hull: int = 16
    """Upper bound on the number of convex pieces (collision geoms)."""
    resolution: int = 1000
    """Sampling resolution of the Hausdorff-distance check."""
    preprocess_resolution: int = 40
    """Voxel resolution of the manifold pre-processing step."""
    seed: int = 0
    """Random seed (deterministic decompositions)."""


DEFAULT_PARAMS = DecompositionParams()


def cache_dir() -> Path:
    root = os.environ.get("DEXFORGE_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "dexforge"
    return base / "coacd"


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def cache_path(path: str | os.PathLike, params: DecompositionParams = DEFAULT_PARAMS) -> Path:
    """Where the decomposition of ``path`` with ``params`` is (or will be) cached."""
    p = _checked_path(path)
    key = hashlib.sha256(f"{file_digest(p)}|{dataclasses.astuple(params)}".encode()).hexdigest()[:32]
    return cache_dir() / f"{key}.npz"


def _checked_path(path: str | os.PathLike | None) -> Path:
    if path is None or str(path) == "":
        raise AssetError("asset 'mesh' needs a mesh file: set `mesh: /path/to/file.obj` on the object")
    p = Path(path).expanduser()
    if not p.is_file():
        raise AssetError(f"mesh file not found: {p} (paths in a scene YAML are relative to the YAML file)")
    if p.suffix.lower() not in SUPPORTED:
        raise AssetError(f"mesh file {p}: unsupported format '{p.suffix}' (supported: {', '.join(SUPPORTED)})")
    return p


@lru_cache(maxsize=32)
def _load_cached(path: str, mtime_ns: int) -> tuple[np.ndarray, np.ndarray, tuple | None]:
    import trimesh

    try:
        loaded = trimesh.load(path, force="mesh", process=True)
    except Exception as exc:  # trimesh raises many types for malformed files
        raise AssetError(f"mesh file {path}: cannot be read ({type(exc).__name__}: {exc})") from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise AssetError(f"mesh file {path}: contains no triangles")
    verts = np.asarray(loaded.vertices, dtype=np.float64)  # [V, 3]
    faces = np.asarray(loaded.faces, dtype=np.int32)  # [F, 3]
    if not np.all(np.isfinite(verts)):
        raise AssetError(f"mesh file {path}: has non-finite vertex coordinates")
    ext = verts.max(0) - verts.min(0)
    if np.any(ext <= 1e-6):
        raise AssetError(f"mesh file {path}: is flat (extents {ext.tolist()}); a solid object is needed")
    lo, hi = verts.min(0), verts.max(0)
    verts = verts - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    return verts, faces, _main_colour(loaded)


def load_mesh(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, tuple | None]:
    """(verts [V, 3] re-centred to the bottom centre, faces [F, 3], rgba or None) of a mesh file."""
    p = _checked_path(path)
    return _load_cached(str(p.resolve()), p.stat().st_mtime_ns)


def _main_colour(mesh) -> tuple | None:
    try:
        vis = mesh.visual
        mat = getattr(vis, "material", None)
        c = getattr(mat, "main_color", None) if mat is not None else None
        if c is None and getattr(vis, "kind", None) in ("vertex", "face"):
            c = np.asarray(vis.vertex_colors).mean(0)
        if c is None:
            return None
        c = np.asarray(c, dtype=float)[:4] / 255.0
        return tuple(float(x) for x in c) if len(c) == 4 else None
    except Exception:  # colour is cosmetic; never fail an import over it
        return None


def convex_decomposition(path: str | os.PathLike, params: DecompositionParams = DEFAULT_PARAMS
                         ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Convex pieces [(verts [V, 3], faces [F, 3])] of the (re-centred, unscaled) mesh, cached on disk."""
    cp = cache_path(path, params)
    if cp.is_file():
        try:
            with np.load(cp) as z:
                n = int(z["n"])
                return [(z[f"v{i}"], z[f"f{i}"]) for i in range(n)]
        except Exception:  # a corrupt cache entry is recomputed
            cp.unlink(missing_ok=True)
    verts, faces, _ = load_mesh(path)
    import coacd

    coacd.set_log_level("error")
    try:
        parts = coacd.run_coacd(coacd.Mesh(verts, faces), threshold=params.threshold,
                                max_convex_hull=params.max_convex_hull, resolution=params.resolution,
                                preprocess_resolution=params.preprocess_resolution, seed=params.seed)
    except Exception as exc:
        raise AssetError(f"mesh file {path}: convex decomposition failed ({exc})") from exc
    pieces = [(np.asarray(v, np.float64), np.asarray(f, np.int32)) for v, f in parts if len(f) >= 4]
    if not pieces:
        raise AssetError(f"mesh file {path}: convex decomposition produced no pieces")
    buf = io.BytesIO()
    arrays = {"n": np.array(len(pieces))}
    for i, (v, f) in enumerate(pieces):
        arrays[f"v{i}"], arrays[f"f{i}"] = v, f
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(cp, buf.getvalue())
    return pieces


def build_mesh_object(path: str | os.PathLike, scale: float = 1.0, *, rgba=None,
                      params: DecompositionParams = DEFAULT_PARAMS, density: float = MESH_DENSITY) -> mujoco.MjSpec:
    """An object spec from a mesh file: visual = the mesh, collision = cached CoACD hulls."""
    verts, faces, colour = load_mesh(path)
    pieces = convex_decomposition(path, params)
    spec, root = new_spec(Path(path).stem)
    mat = material(spec, "surface", rgba or colour or (0.7, 0.7, 0.72, 1.0))
    vis = spec.add_mesh(name="visual")
    vis.uservert = verts.reshape(-1).tolist()
    vis.userface = faces.reshape(-1).tolist()
    vis.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # open/non-manifold meshes are fine visually
    vis.scale = [scale] * 3
    geom(root, G.mjGEOM_MESH, (), mesh="visual", mat=mat, role="visual")
    for i, (v, f) in enumerate(pieces):
        name = add_mesh(spec, f"hull{i}", v, f)
        spec.mesh(name).scale = [scale] * 3
        spec.mesh(name).inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
        geom(root, G.mjGEOM_MESH, (), mesh=name, role="collision", density=density)
    return spec


def mesh_info(req: BuildRequest) -> ObjectInfo:
    """Metadata of a mesh object at the requested scale (size from the mesh bounds, mass from its volume)."""
    if req.mesh is None:
        return MESH_INFO
    s = check_scale(req)
    verts, faces, _ = load_mesh(req.mesh)
    size = tuple(float(x) * s for x in (verts.max(0) - verts.min(0)))
    import trimesh

    tm = trimesh.Trimesh(verts, faces, process=False)
    vol = abs(tm.volume) if tm.is_watertight else tm.convex_hull.volume
    return dataclasses.replace(
        MESH_INFO, size=size, mass=float(MESH_DENSITY * vol * s**3), graspable=max(size[:2]) <= 0.15,
        description=f"an object imported from {Path(req.mesh).name}",
        source=f"user mesh {req.mesh}",
    )


MESH_INFO = ObjectInfo(
    id="mesh", kind="mesh", category="mesh", size=(0.1, 0.1, 0.1), mass=0.5, graspable=True,
    description="an object imported from a mesh file (set `mesh:`); collision via convex decomposition",
    tags=("grasp", "lift", "place", "push"), source="user mesh", license="user-supplied",
)


def _build(req: BuildRequest) -> mujoco.MjSpec:
    s = check_scale(req)
    return build_mesh_object(_checked_path(req.mesh), s, rgba=req.rgba)


OBJECTS.register("mesh", ObjectAsset(info=MESH_INFO, build=_build, info_for=mesh_info))
