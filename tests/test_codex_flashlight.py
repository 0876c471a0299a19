"""The standing flashlight of "illuminate the toy": its geometry, that it stands, that its functional grasps
hold the tube, and the pad press its task uses."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from dexforge.assets.objects import OBJECTS

FL = "functional/flashlight"


def _tool_world():
    """The flashlight alone (free) on the task table, at rest: (built, data, object)."""
    from dexforge.recipes.codex_tasks import TASKS, scene_dict
    from dexforge.scene.builder import build_scene
    from dexforge.scene.io import parse_scene_dict

    sd = scene_dict(TASKS["illuminate_toy"])
    sd["objects"] = sd["objects"][:1]  # the tool only
    b = build_scene(parse_scene_dict(sd))
    d = b.make_data()
    mujoco.mj_forward(b.model, d)
    return b, d, b.object("tool")


def test_standing_flashlight_sites_button_horizontal_beam_up():
    b, d, obj = _tool_world()
    info = OBJECTS.get(FL).info
    assert info.upright and "standing on its tail" in info.description
    axis = d.site_xmat[obj.site_ids["functional_axis"]].reshape(3, 3)[:, 2]
    press = d.site_xmat[obj.site_ids["actuation_dir"]].reshape(3, 3)[:, 2]
    np.testing.assert_allclose(axis, [0, 0, 1], atol=1e-9)  # the beam points up at rest
    assert abs(press[2]) < 1e-9  # the button is pressed horizontally ...
    base = d.xpos[obj.body_id]
    p_act = d.site_xpos[obj.site_ids["activation"]]
    radial = (p_act - base)[:2]
    assert press[:2] @ radial / np.linalg.norm(radial) == pytest.approx(-1.0, abs=1e-9)  # ... into the tube
    assert 0.019 < np.linalg.norm(radial) < 0.025 and 0.08 < p_act[2] - base[2] < 0.15  # on the side, high up
    p_eff = d.site_xpos[obj.site_ids["effector"]]
    assert p_eff[2] - base[2] == pytest.approx(info.size[2], abs=1e-3)  # the lens is the top of the tool
    # the button's slide joint moves along the press direction
    jid = b.model.joint("tool/button").id
    ax = d.xaxis[jid]
    assert ax @ press == pytest.approx(1.0, abs=1e-9)


def test_standing_flashlight_stands_on_its_tail():
    b, d, obj = _tool_world()
    for _ in range(int(round(1.0 / b.model.opt.timestep))):  # 1 s
        mujoco.mj_step(b.model, d)
    up = d.xmat[obj.body_id].reshape(3, 3)[:, 2]
    assert np.degrees(np.arccos(np.clip(up[2], -1, 1))) < 1.0  # still upright
    assert abs(d.xpos[obj.body_id][2] - b.table_top_z) < 2e-3  # the tail cap on the table


def test_synthesized_grasp_puts_pads_on_the_tube_and_a_finger_on_the_button():
    from dexforge.grasp import GraspConfig
    from dexforge.grasp.functional import synthesize
    from dexforge.grasp.hand import FINGER_ORDER, hand_object

    cfg = GraspConfig(table=True)
    gs = synthesize(FL, None, None, num=2, seed=0, config=cfg)
    h = hand_object(FL, True)
    for g in gs:
        assert g.feasible and g.activation_distance <= 0.01
        h.data.qpos[h.free_qadr : h.free_qadr + 7] = g.q[:7]
        h.data.qpos[h.joint_qadr] = g.q[7:]
        mujoco.mj_forward(h.model, h.data)
        k = FINGER_ORDER.index(g.finger)
        near = [h.nearest(int(h.probe_geom[j])) for j in range(4)]
        bodies = [h.model.body(int(h.model.geom_bodyid[n[2]])).name for n in near]
        on_tube = [j for j in range(4) if j != k and not bodies[j].endswith("button")
                   and abs(near[j][0] - h.pad_radius[j]) <= cfg.contact_tol + 1e-4]
        assert len(on_tube) >= 3  # every other pad touches the tube itself
        assert bodies[k].endswith("button")  # the activation pad is on the button
        pts = np.array([n[1] for n in near])
        assert pts[:, 2].min() > 0.01  # no pad under the tube: the tool stands on the table plane z = 0


def test_pad_press_moves_the_activation_pad_along_the_press_direction():
    from dexforge.recipes.codex import gma_config
    from dexforge.recipes.codex_primitive import Episode, GraspMoveActuate
    from dexforge.recipes.codex_tasks import TASKS, scene_dict
    from dexforge.scene.builder import build_scene
    from dexforge.scene.io import parse_scene_dict
    from dexforge.sim.batch import BatchSim

    cfg = gma_config(TASKS["illuminate_toy"])
    assert cfg.press_point == "pad" and cfg.press_depth == pytest.approx(0.05) and cfg.press_standoff > 0
    b = build_scene(parse_scene_dict(scene_dict(TASKS["illuminate_toy"])))
    sim = BatchSim.from_scene(b, 1, seed=0)
    prim = GraspMoveActuate(sim, "tool", cfg)
    sim.reset()
    tp, tq = prim._tool_pose()
    state = sim.get_state()
    sd = prim._scratch
    for finger in (0, 1):  # thumb, index
        mujoco.mj_setState(sim.model, sd, state[0], mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_kinematics(sim.model, sd)
        pad0 = sd.geom_xpos[prim.pad_geoms[finger]].copy()  # the pad's centre now
        # a press direction this finger can follow from here: the way its pad moves when the last joint flexes
        last = sim.layout.qpos_adr[prim.hand[prim.finger_cols[finger][-1]]]
        mujoco.mj_setState(sim.model, sd, state[0], mujoco.mjtState.mjSTATE_INTEGRATION)
        sd.qpos[last] += 0.05
        mujoco.mj_kinematics(sim.model, sd)
        d_obj = sd.geom_xpos[prim.pad_geoms[finger]] - pad0
        d_obj /= np.linalg.norm(d_obj)
        r = sim.model.geom_size[prim.pad_geoms[finger], 0]
        # the activation point one pad radius ahead of the pad: no reach, only the press along d
        p_act_obj = pad0 - tp[0] + r * d_obj  # the tool is unrotated at rest
        ep = Episode(np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]]), np.zeros((1, 16)), np.array([finger]),
                     tp, tq, np.zeros(3), np.array([0.0, 0, 1]), d_obj, p_act_obj)
        dq = prim._press_delta(ep, tp, tq)[0]
        assert np.abs(dq).max() > 0.0 and np.count_nonzero(dq) <= 4  # only the activation finger's joints
        mujoco.mj_setState(sim.model, sd, state[0], mujoco.mjtState.mjSTATE_INTEGRATION)
        sd.qpos[sim.layout.qpos_adr[prim.hand]] += dq
        mujoco.mj_kinematics(sim.model, sd)
        moved = sd.geom_xpos[prim.pad_geoms[finger]] - pad0
        assert moved @ d_obj / np.linalg.norm(moved) > 0.8 and np.linalg.norm(moved) > 0.005  # along d
        # the staged press's reach (press_standoff): the pad stops 1 cm outside the point, i.e. backs off here
        dq_reach = prim._press_delta(ep, tp, tq, -0.01)[0]
        mujoco.mj_setState(sim.model, sd, state[0], mujoco.mjtState.mjSTATE_INTEGRATION)
        sd.qpos[sim.layout.qpos_adr[prim.hand]] += dq_reach
        mujoco.mj_kinematics(sim.model, sd)
        assert (sd.geom_xpos[prim.pad_geoms[finger]] - pad0) @ d_obj < -0.002
        tip_cfg = GraspMoveActuate(sim, "tool", gma_config(TASKS["spray_plant"]))
        dq_tip = tip_cfg._press_delta(ep, tp, tq)[0]  # the fingertip site aimed at the same point instead
        assert np.abs(dq_tip - dq).max() > 1e-3
    assert gma_config(TASKS["spray_plant"]).press_point == "tip"  # the other tasks keep the fingertip press
    from dataclasses import replace

    with pytest.raises(ValueError, match="press_point"):
        GraspMoveActuate(sim, "tool", replace(cfg, press_point="fingernail"))
