"""BatchSim.refreeze and the manipulation primitives (grasp synergy, palm tracking, articulated arc)."""

from __future__ import annotations

import numpy as np
import pytest


def _apple_sim(n=2):
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    cfg = SceneConfig(objects=[{"name": "apple", "asset": "everyday/apple", "pos": [0.15, 0.25, 0.0]}])
    return BatchSim.from_scene(cfg, n, nthread=1)


def test_refreeze_holds_restored_frozen_joints():
    sim = _apple_sim()
    hand = sim.layout.groups["hand"]
    sim.set_control_mode("hand")
    t = sim.robot_qpos_target
    t[:, hand[3]] = 1.2  # curl a finger joint, then record that state
    sim.set_joint_targets(t)
    for _ in range(15):
        sim.step()
    curled = sim.get_state()
    q_curled = sim.robot_qpos[0, hand[3]]
    assert q_curled > 0.8
    sim.reset()
    sim.set_control_mode("arm")  # hand frozen at the reset posture (finger straight)
    sim.set_state(curled)
    sim.refreeze([0])  # world 0 re-frozen at the restored values; world 1 keeps the stale freeze
    for _ in range(15):
        sim.step()
    q = sim.robot_qpos[:, hand[3]]
    assert abs(q[0] - q_curled) < 0.05, q
    import mujoco

    d = mujoco.MjData(sim.model)
    eq = []
    for row in sim.get_state():
        mujoco.mj_setState(sim.model, d, row, mujoco.mjtState.mjSTATE_INTEGRATION)
        eq.append(int(d.eq_active.sum()))
    assert eq[0] >= len(hand) and eq[1] < len(hand), eq  # only the re-frozen world holds the hand by equalities
    with pytest.raises(ValueError):
        sim.refreeze([5])


def test_palm_controller_tracks_a_pose():
    from dexforge.control.primitives import Approach

    sim = _apple_sim()
    sim.set_control_mode("arm")
    prim = Approach(sim)
    goal = sim.palm_pos + np.array([0.05, -0.04, -0.08])
    prim.set_goal(goal, sim.palm_quat.copy(), np.arange(2))
    prim.reset(np.arange(2))
    for _ in range(prim.cfg.move_steps + 20):
        sim.set_joint_targets(prim.targets())
        sim.step()
    assert np.linalg.norm(sim.palm_pos - goal, axis=-1).max() < 0.01


@pytest.mark.skipif(pytest.importorskip("ompl") is None, reason="ompl")
def test_grasp_synergy_and_arc_open_the_cabinet_door():
    from dexforge.control import primitives as P
    from dexforge.control.motion_planning import IKConfig, execute_plan, plan_to_pose
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    cfg = SceneConfig(objects=[{"name": "cabinet", "asset": "articulated/cabinet", "pos": [0.0772, -0.4661, 0.0],
                                "quat": [0.9428702722538304, 0.0, 0.0, -0.33316009619999165]}])
    sim = BatchSim.from_scene(cfg, 1, nthread=1)
    tgt = {"object": "cabinet", "handle": "door_hinge", "approach": "front"}
    from dexforge.control import grasp_pose as G  # the module that reads FINGERS_TO_HINGE

    G.FINGERS_TO_HINGE, old = -1.0, G.FINGERS_TO_HINGE
    try:
        pre, grasp = P.grasp_pose(sim, 0, tgt, standoff=0.08), P.grasp_pose(sim, 0, tgt)
    finally:
        G.FINGERS_TO_HINGE = old
    sim.set_control_mode("arm")
    execute_plan(sim, plan_to_pose(sim.scene, sim.world_data(0), *pre, ik_config=IKConfig(seed=4)))
    res = execute_plan(sim, plan_to_pose(sim.scene, sim.world_data(0), *grasp, ignore_objects=["cabinet"]))
    assert res["pos_error"][0] < 0.03
    sim.set_control_mode("hand")
    g = P.Grasp(sim, lambda s: s.handle_pos("cabinet"))
    g.reset(np.arange(1))
    for _ in range(40):
        sim.set_joint_targets(g.targets())
        sim.step()
    assert (sim.contact_forces("cabinet")[0, :5] > 0.05).sum() >= 3
    sim.set_control_mode("both")
    arc = P.Articulate(sim, "cabinet", "door_hinge", 1.5, cfg=P.PrimitiveConfig(move_steps=100))
    arc.reset(np.arange(1))
    for _ in range(110):
        sim.set_joint_targets(arc.targets())
        sim.step()
    assert sim.joint_qpos("cabinet", "door_hinge")[0] > 0.6


def test_stage_env_residual_on_a_grasp_prior():
    from dexforge.actions.codegen import render_obs, render_reward, render_success
    from dexforge.control.primitives import Grasp
    from dexforge.learn.stage_env import StageEnv
    from dexforge.rewards import StageCode, StageFacts, load_stage_functions

    sim = _apple_sim()
    f = StageFacts(action="grasp", object="apple")
    fns = load_stage_functions(StageCode(render_reward(f), render_success(f), render_obs(f)))
    sim.set_control_mode("hand", action_type="delta")
    prior = Grasp(sim, lambda s: s.object_pos("apple"))
    env = StageEnv(sim, fns, control_mode="hand", episode_steps=30, prior=prior)
    hand = np.setdiff1d(sim.layout.groups["hand"], sim.layout.groups["wrist"])
    q0 = sim.robot_qpos[:, hand].copy()
    for _ in range(30):
        env.step(np.zeros((2, env.action_dim)), auto_reset=False)
    closed = sim.robot_qpos[:, hand]
    assert np.abs(closed - q0).max() > 0.5  # zero residual = the synergy alone closes the hand
    env.reset_worlds(np.arange(2))
    for _ in range(30):
        env.step(np.concatenate([np.ones((1, env.action_dim)), np.zeros((1, env.action_dim))]), auto_reset=False)
    d = sim.robot_qpos[:, hand]
    assert np.abs(d[0] - d[1]).max() <= 0.15 + 0.05  # the residual is bounded by its scale (not cumulative)
    assert np.abs(d[0] - d[1]).max() > 0.01
