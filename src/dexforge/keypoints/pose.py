"""Pose baseline helpers: ``[x, y, z, roll, pitch, yaw]`` poses (extrinsic X-Y-Z: R = Rz Ry Rx), rigid fits.

The pose baseline's model sees object poses instead of keypoints; its program's final pose of the moved
object is turned into target keypoints (the object's keypoints carried by that pose) so both modes are
scored by the same mean keypoint distance.
"""

from __future__ import annotations

import numpy as np

from dexforge.utils.quat import quat_from_euler_xyz, quat_to_mat


def mat_to_rpy(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw [3] of a rotation matrix [3, 3] (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    pitch = -np.arcsin(np.clip(R[2, 0], -1.0, 1.0))
    if abs(np.cos(pitch)) < 1e-6:  # gimbal lock: put everything in yaw
        return np.array([0.0, pitch, np.arctan2(-R[0, 1], R[1, 1])])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


def pose7_to_rpy6(pose: np.ndarray) -> np.ndarray:
    """[x, y, z, qw, qx, qy, qz] -> [x, y, z, roll, pitch, yaw]."""
    p = np.asarray(pose, dtype=float)
    return np.concatenate([p[:3], mat_to_rpy(quat_to_mat(p[3:7]))])


def rpy6_to_pose7(pose: np.ndarray) -> np.ndarray:
    """[x, y, z, roll, pitch, yaw] -> [x, y, z, qw, qx, qy, qz]."""
    p = np.asarray(pose, dtype=float)
    return np.concatenate([p[:3], quat_from_euler_xyz(*p[3:6])])


def kabsch(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R [3, 3] and translation t [3] minimising ``|R @ src_i + t - dst_i|`` (src, dst [k, 3])."""
    cs, cd = src.mean(0), dst.mean(0)
    H = (src - cs).T @ (dst - cd)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return R, cd - R @ cs


def target_pose_from_keypoints(pose7: np.ndarray, cur: np.ndarray, tgt: np.ndarray) -> np.ndarray:
    """The object pose [7] that carries its keypoints from ``cur`` [k, 3] (at ``pose7``) onto ``tgt``."""
    R, t = kabsch(cur, tgt)
    R0 = quat_to_mat(pose7[3:7])
    R1 = R @ R0
    p1 = R @ pose7[:3] + t
    return np.concatenate([p1, rpy6_to_pose7(np.concatenate([p1, mat_to_rpy(R1)]))[3:]])


def keypoints_at_pose(local: np.ndarray, pose7: np.ndarray) -> np.ndarray:
    """World keypoints of body-frame ``local`` [k, 3] at ``pose7`` [7] -> [k, 3] (or [N, 7] -> [N, k, 3])."""
    p = np.asarray(pose7, dtype=float)
    if p.ndim == 1:
        return p[:3] + local @ quat_to_mat(p[3:7]).T
    return p[:, None, :3] + np.einsum("kj,nij->nki", local, quat_to_mat(p[:, 3:7]))
