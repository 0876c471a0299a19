"""Documented synthetic inputs for trial runs (see docs/sandbox.md).

All builders are module-level and take only plain arguments, so ``functools.partial`` of them can be
sent to the trial-run child, which builds the inputs itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

N_ENVS = 4
N_TIPS = 5
N_ARM = 6
N_HAND = 16
N_DOF = N_ARM + N_HAND
N_KEYPOINTS = 8


class SyntheticEnv:
    """A plain batched state object: every attribute is an array with a leading [N] dimension."""

    def __init__(self, **attrs: Any):
        for k, v in attrs.items():
            setattr(self, k, v)

    def __repr__(self) -> str:
        return f"SyntheticEnv({', '.join(sorted(vars(self)))})"


class ObjectState:
    """Pose and velocity of one object: pos [N, 3], quat [N, 4] (w, x, y, z), linvel/angvel [N, 3]."""

    def __init__(self, pos, quat, linvel, angvel):
        self.pos, self.quat, self.linvel, self.angvel = pos, quat, linvel, angvel


def _unit_quat(rng, n):
    import numpy as np

    q = rng.normal(size=(n, 4))
    q[:, 0] = np.abs(q[:, 0]) + 2.0  # near identity
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def reward_arrays(n: int = N_ENVS, seed: int = 0, spec: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The synthetic state as numpy float32 arrays (see :func:`reward_inputs` for the attribute list)."""
    import numpy as np

    rng = np.random.default_rng(seed)

    def u(lo, hi, *shape):
        return rng.uniform(lo, hi, size=(n, *shape)).astype(np.float32)

    palm = u(-0.1, 0.1, 3) + np.array([0.0, 0.0, 0.25], np.float32)
    obj = u(-0.15, 0.15, 3) + np.array([0.05, 0.0, 0.04], np.float32)
    tips = palm[:, None, :] + u(-0.06, 0.06, N_TIPS, 3)
    a: dict[str, Any] = {
        "qpos": u(-1.0, 1.0, N_DOF), "qvel": u(-0.5, 0.5, N_DOF),
        "arm_qpos": u(-1.0, 1.0, N_ARM), "hand_qpos": u(0.0, 1.2, N_HAND),
        "palm_pos": palm, "palm_quat": _unit_quat(rng, n).astype(np.float32), "palm_linvel": u(-0.2, 0.2, 3),
        "fingertip_pos": tips, "fingertip_force": u(0.0, 2.0, N_TIPS),
        "fingertip_contact": rng.uniform(size=(n, N_TIPS)) > 0.5,
        "obj_pos": obj, "obj_quat": _unit_quat(rng, n).astype(np.float32),
        "obj_linvel": u(-0.1, 0.1, 3), "obj_angvel": u(-0.5, 0.5, 3),
        "obj_init_pos": obj - u(-0.02, 0.02, 3),
        "goal_pos": obj + u(-0.2, 0.2, 3), "goal_quat": _unit_quat(rng, n).astype(np.float32),
        "handle_pos": u(0.2, 0.4, 3), "joint_qpos": u(0.0, 1.0), "joint_limits": np.tile(
            np.array([[0.0, 1.57]], np.float32), (n, 1)),
        "progress": u(0.0, 1.0),
        "actions": u(-1.0, 1.0, N_DOF), "prev_actions": u(-1.0, 1.0, N_DOF),
    }
    for name, shape in (spec or {}).items():
        dims = [n if d in ("N", "n", None) else int(d) for d in (shape if isinstance(shape, (list, tuple)) else [shape])]
        a[name] = rng.uniform(-0.5, 0.5, size=dims).astype(np.float32)
    return a


def reward_inputs(
    n: int = N_ENVS, seed: int = 0, backend: str = "torch", spec: Mapping[str, Any] | None = None
) -> tuple[SyntheticEnv, Any]:
    """``(env, action)`` for ``compute_dense_reward`` / ``evaluate`` / ``obs_extra``.

    env attributes ([N] leading dim, N=4, float32 unless noted): ``qpos``/``qvel`` [N, 22], ``arm_qpos``
    [N, 6], ``hand_qpos`` [N, 16], ``palm_pos`` [N, 3], ``palm_quat`` [N, 4], ``palm_linvel`` [N, 3],
    ``fingertip_pos`` [N, 5, 3], ``fingertip_force`` [N, 5], ``fingertip_contact`` bool [N, 5],
    ``obj_pos``/``obj_init_pos``/``goal_pos`` [N, 3], ``obj_quat``/``goal_quat`` [N, 4],
    ``obj_linvel``/``obj_angvel`` [N, 3], ``handle_pos`` [N, 3], ``joint_qpos`` [N],
    ``joint_limits`` [N, 2], ``progress`` [N], ``actions``/``prev_actions`` [N, 22]; plus
    ``objects`` {"object", "goal"} -> :class:`ObjectState`, ``num_envs``, ``device`` ("cpu"), ``dt``
    (0.05). ``backend`` "torch" gives torch tensors, "numpy" numpy arrays. ``spec`` adds attributes:
    name -> shape with "N" for the batch dimension.
    """
    arrs = reward_arrays(n, seed, spec)
    if backend == "torch":
        import torch

        conv = {k: torch.from_numpy(v) for k, v in arrs.items()}
    else:
        conv = dict(arrs)
    action = conv.pop("actions")
    zeros3 = conv["obj_linvel"] * 0
    objects = {
        "object": ObjectState(conv["obj_pos"], conv["obj_quat"], conv["obj_linvel"], conv["obj_angvel"]),
        "goal": ObjectState(conv["goal_pos"], conv["goal_quat"], zeros3, zeros3),
    }
    env = SyntheticEnv(num_envs=n, device="cpu", dt=0.05, objects=objects, **conv)
    return env, action


def env_only_inputs(n: int = N_ENVS, seed: int = 0, backend: str = "torch",
                    spec: Mapping[str, Any] | None = None) -> tuple[SyntheticEnv]:
    """``(env,)`` for ``evaluate(env)`` and ``obs_extra(env)``."""
    return (reward_inputs(n, seed, backend, spec)[0],)


def random_keypoints(n: int = N_KEYPOINTS, seed: int = 0) -> dict[str, Any]:
    """Keypoints "1".."n" uniformly in a tabletop box x in [0.2, 0.7], y in [-0.3, 0.3], z in [0.0, 0.15] m."""
    import numpy as np

    rng = np.random.default_rng(seed)
    lo = np.array([0.2, -0.3, 0.0])
    hi = np.array([0.7, 0.3, 0.15])
    return {str(i + 1): rng.uniform(lo, hi) for i in range(n)}


def keypoint_inputs(keypoints: Mapping[str, Any] | None = None, n: int = N_KEYPOINTS, seed: int = 0) -> tuple[dict]:
    import numpy as np

    kp = keypoints if keypoints is not None else random_keypoints(n, seed)
    return ({str(k): np.asarray(v, dtype=float).copy() for k, v in kp.items()},)


def random_poses(n: int = 4, seed: int = 0) -> dict[str, Any]:
    """Object poses "1".."n": [x, y, z, roll, pitch, yaw] on the table, angles in radians."""
    import numpy as np

    rng = np.random.default_rng(seed)
    lo = np.array([0.2, -0.3, 0.0, -0.1, -0.1, -np.pi])
    hi = np.array([0.7, 0.3, 0.1, 0.1, 0.1, np.pi])
    return {str(i + 1): rng.uniform(lo, hi) for i in range(n)}


def pose_inputs(poses: Mapping[str, Any] | None = None, n: int = 4, seed: int = 0) -> tuple[dict]:
    import numpy as np

    p = poses if poses is not None else random_poses(n, seed)
    return ({str(k): np.asarray(v, dtype=float).copy() for k, v in p.items()},)


GUIDANCE_B, GUIDANCE_H, GUIDANCE_D = 2, 8, 12


def guidance_inputs(b: int = GUIDANCE_B, h: int = GUIDANCE_H, d: int = GUIDANCE_D, seed: int = 0) -> tuple[Any, dict]:
    """``(traj, ctx)``: traj float32 [B=2, H=8, D=12] with requires_grad; indices 0:3 hand (palm)
    position, 3:6 object position, 6:9 object/joint state, 9:12 actions. ctx: ``goal`` [B, 3],
    ``contact_point`` [B, 3], ``hand_idx`` [0, 1, 2], ``object_idx`` [3, 4, 5], ``action_idx``
    [9, 10, 11], ``horizon`` H, ``dt`` 0.05, ``threshold`` 0.05."""
    import torch

    g = torch.Generator().manual_seed(seed)
    traj = (torch.rand(b, h, d, generator=g) * 0.4 - 0.2).requires_grad_(True)
    ctx = {
        "goal": torch.rand(b, 3, generator=g) * 0.3,
        "contact_point": torch.rand(b, 3, generator=g) * 0.3,
        "hand_idx": [0, 1, 2], "object_idx": [3, 4, 5], "state_idx": [6, 7, 8], "action_idx": [9, 10, 11],
        "horizon": h, "dt": 0.05, "threshold": 0.05,
    }
    return traj, ctx
