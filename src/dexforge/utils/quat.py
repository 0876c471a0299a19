"""Quaternion helpers, [w, x, y, z] order (MuJoCo's), batched over leading axes."""

from __future__ import annotations

import numpy as np


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b``. a, b: [..., 4] -> [..., 4]."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_from_axis_angle(axis, angle: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def quat_from_euler_xyz(rx: float, ry: float, rz: float) -> np.ndarray:
    """Extrinsic X then Y then Z rotation (degrees are the caller's business: radians in)."""
    qx = quat_from_axis_angle([1, 0, 0], rx)
    qy = quat_from_axis_angle([0, 1, 0], ry)
    qz = quat_from_axis_angle([0, 0, 1], rz)
    return quat_mul(qz, quat_mul(qy, qx))


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """[..., 4] -> [..., 3, 3]."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v [..., 3] by unit quaternions q [..., 4] (v + 2w(u x v) + 2u x (u x v))."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle (rad) between orientations a and b. [..., 4] -> [...]."""
    d = np.abs(np.sum(np.asarray(a) * np.asarray(b), axis=-1))
    return 2.0 * np.arccos(np.clip(d, -1.0, 1.0))


def quat_from_axis_angle_batch(axis: np.ndarray, ang: np.ndarray) -> np.ndarray:
    """Quaternions [n, 4] of rotations by ``ang`` [n] (rad) about unit axes ``axis`` [n, 3]."""
    h = np.asarray(ang, dtype=float)[:, None] / 2
    return np.concatenate([np.cos(h), np.sin(h) * np.asarray(axis, dtype=float)], -1)


def quat_error(q_des: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Axis-angle [n, 3] (world frame) rotating ``q`` [n, 4] onto ``q_des`` [n, 4] (shortest way)."""
    d = quat_mul(q_des, quat_conj(q))  # [n, 4]
    d = d * np.where(d[:, :1] < 0, -1.0, 1.0)
    s = np.linalg.norm(d[:, 1:], axis=-1, keepdims=True)
    ang = 2 * np.arctan2(s, d[:, :1])
    return np.where(s > 1e-9, d[:, 1:] / np.maximum(s, 1e-12) * ang, 0.0)


def quat_slerp(q0: np.ndarray, q1: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Spherical interpolation [n, 4] between quaternions [n, 4] at fractions ``u`` [n] (shortest arc)."""
    dot = (q0 * q1).sum(-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot).clip(-1, 1)
    th = np.arccos(dot)
    s = np.sin(th)
    u = np.asarray(u, dtype=float)[:, None]
    a = np.where(s > 1e-6, np.sin((1 - u) * th) / np.maximum(s, 1e-9), 1 - u)
    b = np.where(s > 1e-6, np.sin(u * th) / np.maximum(s, 1e-9), u)
    q = a * q0 + b * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_from_mat(mat: np.ndarray) -> np.ndarray:
    """Rotation matrices [..., 3, 3] -> unit quaternions [..., 4] (w >= 0), vectorised Shepperd's method:
    each entry uses the candidate built from its largest of (w, x, y, z), so no division by a small number."""
    r = np.asarray(mat, dtype=float)
    lead = r.shape[:-2]
    r = r.reshape(-1, 3, 3)
    d0, d1, d2 = r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]
    a, b, c = r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]
    e, f, g = r[:, 0, 1] + r[:, 1, 0], r[:, 0, 2] + r[:, 2, 0], r[:, 1, 2] + r[:, 2, 1]
    cand = np.stack([
        np.stack([1 + d0 + d1 + d2, a, b, c], -1),
        np.stack([a, 1 + d0 - d1 - d2, e, f], -1),
        np.stack([b, e, 1 - d0 + d1 - d2, g], -1),
        np.stack([c, f, g, 1 - d0 - d1 + d2], -1),
    ], 1)  # [M, 4 candidates, 4]
    k = np.argmax(np.einsum("nii->ni", cand), axis=-1)  # [M] candidate with the largest 4 * component^2
    q = np.take_along_axis(cand, k[:, None, None], 1)[:, 0]  # [M, 4]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q = q * np.where(q[:, :1] < 0, -1.0, 1.0)
    return q.reshape(*lead, 4)
