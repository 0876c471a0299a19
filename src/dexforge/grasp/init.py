"""Initial samples q0 for functional grasp optimization (CoDex appendix A.2, after Frogger's sampler).

For a randomly chosen activation finger (one of the four) the hand pose is solved in closed form — the
floating base's inverse kinematics for one pad: with the fingers at a random pre-shape, rotate the hand so
the pad faces along ``d_act`` (at a roll about ``d_act`` spread over ``candidates`` values), translate it
so the pad touches the surface at ``p_act``, then close each other finger along a flexion line until its
pad first meets the surface (a coarse scan, then bisection on the pad distance). The candidate with the least penetration plus
summed pad gap is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dexforge.grasp.hand import FINGER_ORDER, IX_JOINTS, NX, PROBE_RADIUS, HandObject

_OPEN = {"finger": (0.1, 0.0, 0.1, 0.1), "thumb": (0.6, 0.3, 0.1, 0.1)}
"""Open pre-shape per joint (mcp, rot, pip, dip) / (cmc, axl, mcp, ipl), rad."""
_CLOSED = {"finger": (1.9, 0.0, 1.6, 1.4), "thumb": (1.9, 1.2, 1.6, 1.2)}
"""Fully closed shape along the same joints, rad (inside the LEAP ranges)."""
_ACT_RANGE = {"finger": ((0.2, 1.0), (-0.15, 0.15), (0.2, 0.9), (0.1, 0.7)),
              "thumb": ((0.5, 1.5), (0.2, 1.0), (0.1, 0.8), (0.1, 0.7))}
"""Uniform ranges of the activation finger's random pre-shape, rad."""
SCAN_STEPS = 8
"""Samples along the open->closed line before bisecting the first touch (the distance is not monotone:
a finger that misses the object passes it)."""
BISECT_STEPS = 6
PEN_WEIGHT = 3.0
"""Weight of summed penetration (m) against summed pad gap (m) when ranking candidates."""
NZ_WEIGHT = 0.02
"""Metres of score per unit of summed side-pad normal excess over ``max_support_nz``."""


@dataclass(frozen=True)
class InitialSample:
    """A starting point for the optimizer."""

    finger: str
    ref_pos: np.ndarray  # [3] hand base position (world)
    ref_quat: np.ndarray  # [4] hand base orientation
    x0: np.ndarray  # [22] decision vector (pose offsets 0, joints)


def _kind(f: str) -> str:
    return "thumb" if f == "thumb" else "finger"


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation matrix [3, 3] taking unit a onto unit b (shortest arc)."""
    v = np.cross(a, b)
    c = float(a @ b)
    if c < -1 + 1e-9:  # opposite: any perpendicular axis
        axis = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1 + c)


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)


def surface_normal(h: HandObject, point: np.ndarray, step: float = 1e-3) -> np.ndarray:
    """Outward unit normal of the object surface near ``point`` [3]: central difference of the distance."""
    grad = np.zeros(3)
    for a in range(3):
        e = np.zeros(3)
        e[a] = step
        grad[a] = (h.point_distance(point + e) - h.point_distance(point - e)) / (2 * step)
    return grad / max(np.linalg.norm(grad), 1e-12)


def _pad_state(h: HandObject, joints: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Pad centre and facing direction of finger k in the hand base frame (hand at the identity)."""
    q = h.qpos(np.zeros(3), np.array([1.0, 0, 0, 0]), np.concatenate([np.zeros(6), joints]))
    h.set_qpos(q, jacobians=False)
    R = h.data.xmat[h.pad_body[k]].reshape(3, 3)
    return h.data.geom_xpos[h.probe_geom[k]].copy(), R @ h.pad_dir_local[k]


def _close_finger(h: HandObject, ref_pos, ref_quat, x: np.ndarray, f: str) -> None:
    """Flex finger f along its open->closed line until the pad touches (in place on x)."""
    k = FINGER_ORDER.index(f)
    idx = IX_JOINTS.start + h.finger_joint_index[f]
    lo_j, hi_j = h.joint_range[h.finger_joint_index[f]].T
    a = np.clip(np.asarray(_OPEN[_kind(f)]), lo_j, hi_j)
    b = np.clip(np.asarray(_CLOSED[_kind(f)]), lo_j, hi_j)
    b[1] = a[1] = x[idx[1]]  # keep the spread (rot/axl) of the pre-shape for fingers
    if f == "thumb":
        a[1] = b[1] = x[idx[1]]

    h.set_qpos(h.qpos(ref_pos, ref_quat, x), jacobians=False)
    qadr = h.joint_qadr[h.finger_joint_index[f]]
    d = h.data

    def dist(s: float) -> float:  # only this finger's joints change: write them and redo kinematics
        x[idx] = a + s * (b - a)
        d.qpos[qadr] = x[idx]
        mujoco.mj_kinematics(h.model, d)
        return h.nearest(int(h.probe_geom[k]))[0] - h.pad_radius[k]

    grid = np.linspace(0.0, 1.0, SCAN_STEPS + 1)
    ds = []
    for i, sv in enumerate(grid):
        ds.append(dist(sv))
        if ds[-1] <= 0:  # first touch along the line: bisect between the previous sample and this one
            if i == 0:
                return
            lo, hi = grid[i - 1], sv
            for _ in range(BISECT_STEPS):
                mid = 0.5 * (lo + hi)
                if dist(mid) > 0:
                    lo = mid
                else:
                    hi = mid
            dist(hi)
            return
    dist(grid[int(np.argmin(ds))])  # never touches: stop where the pad came closest


def _preshape(h: HandObject, finger: str, rng: np.random.Generator) -> np.ndarray:
    joints = np.zeros(16)
    for f in FINGER_ORDER:
        idx = h.finger_joint_index[f]
        if f == finger:
            rngs = np.asarray(_ACT_RANGE[_kind(f)])
            joints[idx] = rng.uniform(rngs[:, 0], rngs[:, 1])
        else:
            joints[idx] = np.asarray(_OPEN[_kind(f)]) + rng.normal(0, 0.05, 4)
    return np.clip(joints, h.joint_range[:, 0], h.joint_range[:, 1])


def sample_initial(h: HandObject, p_act: np.ndarray, d_act: np.ndarray, rng: np.random.Generator, *,
                   finger: str | None = None, candidates: int = 24,
                   max_support_nz: float | None = None) -> InitialSample:
    """One q0 with ``finger`` (random if None) as the activation finger at p_act, pad along d_act.

    ``candidates`` (pre-shape, roll) pairs are solved and closed; the kept one has the least penetration
    (hand/object and finger/finger), then the smallest summed pad-to-surface distance of the other fingers;
    with ``max_support_nz`` (``GraspConfig``) also the least summed excess of the other pads' outward
    surface-normal z over it (``NZ_WEIGHT`` m per unit).
    """
    finger = finger or FINGER_ORDER[int(rng.integers(4))]
    k = FINGER_ORDER.index(finger)
    d_act = np.asarray(d_act, float) / np.linalg.norm(d_act)
    n_s = surface_normal(h, p_act)
    target_c = p_act + h.pad_radius[k] * n_s  # pad centre one radius off the surface at p_act
    best = None
    psi0 = rng.uniform(0, 2 * np.pi)
    for i in range(candidates):
        joints = _preshape(h, finger, rng)
        c_h, u_h = _pad_state(h, joints, k)
        R = _axis_rotation(d_act, psi0 + 2 * np.pi * i / candidates) @ _rotation_between(u_h, d_act)
        pos = target_c - R @ c_h
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, R.reshape(-1))
        x = np.concatenate([np.zeros(6), joints])
        for f in FINGER_ORDER:
            if f != finger:
                _close_finger(h, pos, quat, x, f)
        h.set_qpos(h.qpos(pos, quat, x), jacobians=False)
        val, _ = h.penetration(None)
        pen = float(np.sum(np.clip(-val, 0, None)))
        gap, nz_ex = 0.0, 0.0
        for j in range(4):
            if j == k:
                continue
            dist, pt, _ = h.nearest(int(h.probe_geom[j]))
            gap += abs(dist - h.pad_radius[j])
            if max_support_nz is not None:
                c = h.data.geom_xpos[h.probe_geom[j]]
                nz_ex += max(h._normal_at(c, pt, dist - PROBE_RADIUS)[2] - max_support_nz, 0.0)
        score = PEN_WEIGHT * pen + gap + NZ_WEIGHT * nz_ex
        if best is None or score < best[0]:
            best = (score, pos, quat, x.copy())
    _, pos, quat, x = best
    assert x.shape == (NX,)
    return InitialSample(finger=finger, ref_pos=pos, ref_quat=quat, x0=x)


__all__ = ["InitialSample", "sample_initial", "surface_normal"]
