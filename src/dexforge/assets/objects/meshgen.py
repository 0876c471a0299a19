"""Procedural triangle meshes in numpy: solids of revolution and swept tubes.

Every function returns ``(verts [V, 3] float64, faces [F, 3] int32)`` forming a closed surface with
outward (counter-clockwise) winding, so MuJoCo computes a positive volume.
"""

from __future__ import annotations

import numpy as np


def lathe(profile: np.ndarray, segments: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """Revolve a profile about +z.

    ``profile`` [K, 2] holds (radius, z) points walked from the bottom pole to the top pole: the first and
    last points must lie on the axis (radius 0), which makes the surface closed. Walking the outer skin up
    and the inner skin back down yields a hollow shell (bowl, cup) as one closed surface.
    """
    p = np.asarray(profile, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        raise ValueError("profile must be [K>=3, 2] (radius, z)")
    if p[0, 0] > 1e-9 or p[-1, 0] > 1e-9:
        raise ValueError("profile must start and end on the axis (radius 0)")
    inner = p[1:-1]  # [K-2, 2] rings
    th = np.linspace(0, 2 * np.pi, segments, endpoint=False)  # [S]
    rings = np.stack(
        [inner[:, :1] * np.cos(th)[None], inner[:, :1] * np.sin(th)[None], np.repeat(inner[:, 1:], segments, 1)],
        axis=-1,
    )  # [R, S, 3]
    verts = np.concatenate([[[0, 0, p[0, 1]]], rings.reshape(-1, 3), [[0, 0, p[-1, 1]]]])
    return orient_outward(verts, _capped_ring_faces(len(inner), segments))


def _capped_ring_faces(n_rings: int, segments: int) -> np.ndarray:
    """Faces [F, 3] of vertices laid out as (start cap, n_rings rings of ``segments``, end cap)."""
    start, end = 0, 1 + n_rings * segments

    def vid(r, k):
        return 1 + r * segments + (k % segments)

    faces = []
    for k in range(segments):
        faces.append((start, vid(0, k + 1), vid(0, k)))
        faces.append((end, vid(n_rings - 1, k), vid(n_rings - 1, k + 1)))
    for r in range(n_rings - 1):
        for k in range(segments):
            a, b, c, d = vid(r, k), vid(r, k + 1), vid(r + 1, k + 1), vid(r + 1, k)
            faces.append((a, b, c))
            faces.append((a, c, d))
    return np.asarray(faces, dtype=np.int32)


def tube(path: np.ndarray, radii: np.ndarray, segments: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """A closed tube swept along ``path`` [K, 3] with per-point ``radii`` [K]; ends are capped."""
    path = np.asarray(path, dtype=np.float64)
    radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(path),))
    tang = np.gradient(path, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)  # [K, 3]
    ref = np.array([0.0, 0.0, 1.0]) if abs(tang[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    normals = []
    n = ref - tang[0] * (ref @ tang[0])
    n /= np.linalg.norm(n)
    for t in tang:  # parallel transport of the frame
        n = n - t * (n @ t)
        n /= np.linalg.norm(n)
        normals.append(n)
    normals = np.asarray(normals)  # [K, 3]
    binormals = np.cross(tang, normals)  # [K, 3]
    th = np.linspace(0, 2 * np.pi, segments, endpoint=False)  # [S]
    ring = (np.cos(th)[None, :, None] * normals[:, None] + np.sin(th)[None, :, None] * binormals[:, None])
    rings = path[:, None] + radii[:, None, None] * ring  # [K, S, 3]
    verts = np.concatenate([[path[0]], rings.reshape(-1, 3), [path[-1]]])
    return orient_outward(verts, _capped_ring_faces(len(path), segments))


def box_mesh(half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box [8 verts, 12 faces] with half extents ``half`` [3]."""
    h = np.asarray(half, dtype=np.float64)
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64) * h
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], dtype=np.int32)
    return orient_outward(v, f)


def signed_volume(verts: np.ndarray, faces: np.ndarray) -> float:
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]  # [F, 3] each
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def orient_outward(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if signed_volume(verts, faces) < 0:
        faces = faces[:, ::-1].copy()
    return verts, faces.astype(np.int32)


def rotate(verts: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotate verts [V, 3] by the 3x3 matrix ``R``."""
    return np.asarray(verts) @ np.asarray(R).T
