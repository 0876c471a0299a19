"""Batched rotation helpers used by the state API ([w, x, y, z] quaternions)."""

from __future__ import annotations

import numpy as np


def mat_to_quat(mat: np.ndarray) -> np.ndarray:
    """Rotation matrices [..., 9] or [..., 3, 3] -> unit quaternions [..., 4] with w >= 0."""
    m = np.asarray(mat, dtype=float)
    m = m.reshape(*m.shape[:-2], 9) if m.shape[-2:] == (3, 3) else m
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = np.moveaxis(m, -1, 0)
    # Shepperd's method, all four branches evaluated and the best-conditioned one kept
    t = np.stack([m00 + m11 + m22, m00 - m11 - m22, -m00 + m11 - m22, -m00 - m11 + m22], axis=-1)
    k = np.argmax(t, axis=-1)
    r = np.sqrt(np.maximum(1.0 + np.take_along_axis(t, k[..., None], -1)[..., 0], 1e-12))
    s = 0.5 / r
    cand = np.stack(
        [
            np.stack([0.5 * r, (m21 - m12) * s, (m02 - m20) * s, (m10 - m01) * s], -1),
            np.stack([(m21 - m12) * s, 0.5 * r, (m01 + m10) * s, (m02 + m20) * s], -1),
            np.stack([(m02 - m20) * s, (m01 + m10) * s, 0.5 * r, (m12 + m21) * s], -1),
            np.stack([(m10 - m01) * s, (m02 + m20) * s, (m12 + m21) * s, 0.5 * r], -1),
        ],
        axis=-2,
    )  # [..., 4 branches, 4]
    q = np.take_along_axis(cand, k[..., None, None].repeat(4, -1), -2)[..., 0, :]
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v [..., 3] by unit quaternions q [..., 4]."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)
