"""Batched Δ-pose IK: forward kinematics and Jacobians equal MuJoCo's, solves reach their targets within
the joint limits, all worlds at once."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest


@pytest.fixture(scope="module")
def franka():
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    sim = BatchSim.from_scene(SceneConfig(robot={"name": "franka_gripper"}), 8, nthread=1)
    return sim


def _random_arm_q(ik, n, seed=0):
    rng = np.random.default_rng(seed)
    q = np.tile(ik.model.qpos0, (n, 1))
    q[:, ik.arm_qadr] = rng.uniform(ik.lo, ik.hi, (n, len(ik.arm)))
    return q


@pytest.mark.parametrize("robot", ["franka_gripper", "franka_leap"])
def test_forward_kinematics_and_jacobian_match_mujoco(robot):
    from dexforge.control.ik import BatchedDeltaPoseIK
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    sim = BatchSim.from_scene(SceneConfig(robot={"name": robot}), 1, nthread=1)
    m = sim.model
    ik = BatchedDeltaPoseIK(m, sim.layout)
    q = _random_arm_q(ik, 16)
    p, quat, jac = ik.forward(q)  # [16, 3], [16, 4], [16, 6, 7]
    assert p.shape == (16, 3) and quat.shape == (16, 4) and jac.shape == (16, 6, len(ik.arm))
    d = mujoco.MjData(m)
    dofs = sim.layout.dof_adr[ik.arm]
    for i in range(16):
        d.qpos[:] = q[i]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, ik.site)
        want_q = np.zeros(4)
        mujoco.mju_mat2Quat(want_q, d.site_xmat[ik.site])
        np.testing.assert_allclose(p[i], d.site_xpos[ik.site], atol=1e-12)
        assert min(np.abs(quat[i] - want_q).max(), np.abs(quat[i] + want_q).max()) < 1e-12
        np.testing.assert_allclose(jac[i], np.vstack([jp, jr])[:, dofs], atol=1e-12)


def test_mat_to_quat_round_trip_including_half_turns():
    from dexforge.utils.quat import quat_from_mat as mat_to_quat

    rng = np.random.default_rng(3)
    q = rng.normal(size=(200, 4))
    q[:20, 0] = 0.0  # 180-degree rotations: w = 0
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    mats = np.zeros((200, 9))
    for i in range(200):
        mujoco.mju_quat2Mat(mats[i], q[i])
    r = mat_to_quat(mats.reshape(-1, 3, 3))
    err = np.minimum(np.abs(r - q).max(1), np.abs(r + q).max(1))
    assert err.max() < 1e-12
    assert (r[:, 0] >= 0).all()
    np.testing.assert_allclose(mat_to_quat(mats[5].reshape(3, 3)), r[5])  # one [3, 3] matrix -> [4]


def test_delta_solve_reaches_target_in_all_worlds(franka):
    from dexforge.control.ik import BatchedDeltaPoseIK, DLSSettings
    from dexforge.utils.quat import quat_angle, quat_mul

    ik = BatchedDeltaPoseIK(franka.model, franka.layout, DLSSettings(iterations=6))
    q = _random_arm_q(ik, 32, seed=1)
    q[:, ik.arm_qadr] = 0.5 * q[:, ik.arm_qadr] + 0.5 * np.clip(franka.robot_qpos[0, ik.arm], ik.lo, ik.hi)
    p0, q0, _ = ik.forward(q)
    rng = np.random.default_rng(2)
    dpos = rng.uniform(-0.02, 0.02, (32, 3))
    drot = rng.uniform(-0.05, 0.05, (32, 3))
    sol = ik.solve_delta(q, np.concatenate([p0, q0], -1), dpos, drot)  # [32, 7]
    q2 = q.copy()
    q2[:, ik.arm_qadr] = sol
    p2, quat2, _ = ik.forward(q2)
    ang = np.linalg.norm(drot, axis=-1, keepdims=True)
    dq = np.concatenate([np.cos(ang / 2), np.sin(ang / 2) * drot / ang], -1)
    assert np.abs(p2 - (p0 + dpos)).max() < 1e-3
    assert quat_angle(quat2, quat_mul(dq, q0)).max() < 5e-3
    # a zero delta is a fixed point
    same = ik.solve_delta(q, np.concatenate([p0, q0], -1), np.zeros((32, 3)), np.zeros((32, 3)))
    np.testing.assert_allclose(same, q[:, ik.arm_qadr], atol=1e-9)


def test_unreachable_target_respects_joint_limits(franka):
    from dexforge.control.ik import BatchedDeltaPoseIK

    ik = BatchedDeltaPoseIK(franka.model, franka.layout)
    q = np.tile(franka.model.qpos0, (4, 1))
    q[:, ik.arm_qadr] = franka.robot_qpos[0, ik.arm]
    p0, q0, _ = ik.forward(q)
    far = p0 + np.array([[3.0, 0, 0], [0, 3.0, 0], [0, 0, 3.0], [-3.0, -3.0, -3.0]])  # out of reach
    sol = ik.solve(q, far, q0)
    assert np.isfinite(sol).all()
    assert (sol >= ik.lo - 1e-12).all() and (sol <= ik.hi + 1e-12).all()
    q2 = q.copy()
    q2[:, ik.arm_qadr] = sol
    p2, _, _ = ik.forward(q2)
    # the solve still moves the EE towards each unreachable target
    assert (np.linalg.norm(far - p2, axis=-1) < np.linalg.norm(far - p0, axis=-1)).all()


def test_ee_delta_actions_use_the_batched_solver(franka):
    """BatchSim's ``ee_delta`` action type goes through the batched solver (no mink call per world)."""
    from dexforge.control.ik import BatchedDeltaPoseIK

    franka.reset()
    franka.set_control_mode("arm", action_type="ee_delta")
    a = np.zeros((franka.num_envs, franka.action_dim))
    a[:, 2] = -1.0  # down
    z0 = franka.ee_pose[:, 2].copy()
    for _ in range(5):
        franka.step(a)
    assert isinstance(franka._ik, BatchedDeltaPoseIK)
    assert (franka.ee_pose[:, 2] < z0 - 0.03).all()
    franka.set_control_mode("both", action_type="delta")
