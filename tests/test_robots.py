"""Registry tests: every registered robot builds, compiles, names what it promises, holds and tracks.

Parameterized over ``ROBOTS.names()``, so a newly registered robot is tested automatically.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest

from dexforge.assets.robots import CONTACT_GROUPS, FINGERS, ROBOTS
from dexforge.assets.robots.options import apply_solver
from dexforge.errors import AssetError

DT = 1.0 / 120.0
REQUIRED = ("adroit", "franka_gripper", "franka_leap", "leap", "shadow", "ur10e_shadow")
ROBOT_IDS = ROBOTS.names()


def _scene_spec(robot_id: str) -> mujoco.MjSpec:
    """Robot spec + a floor below it, with the robot's solver settings and the scene timestep."""
    info = ROBOTS.get(robot_id).info
    spec = ROBOTS.get(robot_id).build()
    spec.worldbody.add_geom(name="test_floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1], pos=[0, 0, -0.8])
    apply_solver(spec, info.solver)
    spec.option.timestep = DT
    return spec


@functools.cache
def _model(robot_id: str) -> mujoco.MjModel:
    return _scene_spec(robot_id).compile()


def _home(model: mujoco.MjModel, robot_id: str) -> tuple[mujoco.MjData, np.ndarray]:
    """Data at the home pose and the home ctrl vector [nu]."""
    info = ROBOTS.get(robot_id).info
    data = mujoco.MjData(model)
    for joint, value in info.home_qpos.items():
        data.qpos[model.joint(joint).qposadr[0]] = value
    ctrl = np.array([data.qpos[model.joint(j).qposadr[0]] for j in info.joints])  # [nu]
    data.ctrl[:] = ctrl
    mujoco.mj_forward(model, data)
    return data, ctrl


def _joint_qpos(model, data, joints) -> np.ndarray:
    return np.array([data.qpos[model.joint(j).qposadr[0]] for j in joints])


def test_required_robots_registered():
    assert set(REQUIRED) <= set(ROBOT_IDS)


def test_unknown_robot_is_a_typed_error():
    with pytest.raises(AssetError, match="unknown robot"):
        ROBOTS.get("shadw")


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_spec_is_robot_only(robot_id):
    spec = ROBOTS.get(robot_id).build()
    roots = spec.worldbody.bodies
    assert len(roots) == 1, "exactly one root body under worldbody"
    assert len(spec.worldbody.geoms) == 0 and len(spec.lights) == 0
    assert len(spec.worldbody.joints) == 0 and len(roots[0].joints) == 0, "the root body is a fixed mount"
    # a fresh spec per call
    assert ROBOTS.get(robot_id).build() is not spec


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_info_names_exist_and_actuators_match_joints(robot_id):
    info = ROBOTS.get(robot_id).info
    model = _model(robot_id)
    assert info.id == robot_id
    assert model.nu == len(info.joints) == len(info.actuators)
    for i, (joint, act) in enumerate(zip(info.joints, info.actuators, strict=True)):
        a = model.actuator(act)
        assert a.id == i, f"actuator {act} must be #{i}"
        assert model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
        j = model.joint(joint)
        assert model.actuator_trnid[i, 0] == j.id, f"{act} must drive {joint}"
        # position servo: gain kp, bias -kp * q; ctrlrange equals the joint range
        kp = model.actuator_gainprm[i, 0]
        assert kp > 0 and model.actuator_biasprm[i, 1] == pytest.approx(-kp)
        assert model.jnt_limited[j.id]
        np.testing.assert_allclose(model.actuator_ctrlrange[i], model.jnt_range[j.id], atol=1e-6)
    for site in [info.palm_site, *info.fingertip_sites.values()] + ([info.ee_site] if info.ee_site else []):
        model.site(site)
    assert list(info.fingertip_sites) == [f for f in FINGERS if f in info.fingertip_sites]
    assert set(info.contact_bodies) == set(CONTACT_GROUPS)
    for bodies in info.contact_bodies.values():
        for b in bodies:
            model.body(b)
    assert info.contact_bodies["palm"], "every robot has a palm/hand body"
    for group in ("arm", "hand", *FINGERS, "wrist_lift"):
        assert group in info.joint_groups, group
        assert set(info.joint_groups[group]) <= set(info.joints), group
    assert len(info.joint_groups["wrist_lift"]) == 1
    for finger in FINGERS:
        assert bool(info.joint_groups[finger]) == (finger in info.fingertip_sites)
        has_contacts = bool(info.contact_bodies[{"thumb": "th", "index": "ff", "middle": "mf", "ring": "rf",
                                                  "little": "lf"}[finger]])
        assert has_contacts == (finger in info.fingertip_sites)
    assert set(info.joint_groups["arm"]).isdisjoint(info.joint_groups["hand"])
    assert set(info.joint_groups["arm"]) | set(info.joint_groups["hand"]) == set(info.joints)
    for passive, driver in info.coupled_joints.items():
        model.joint(passive)
        assert driver in info.joints and passive not in info.joints
    assert {"integrator", "cone", "impratio"} <= set(info.solver)


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_home_within_joint_ranges(robot_id):
    info = ROBOTS.get(robot_id).info
    model = _model(robot_id)
    for joint, value in info.home_qpos.items():
        lo, hi = model.jnt_range[model.joint(joint).id]
        assert lo <= value <= hi, f"{joint}={value} outside [{lo}, {hi}]"


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_holds_home_pose(robot_id):
    info = ROBOTS.get(robot_id).info
    model = _model(robot_id)
    data, ctrl = _home(model, robot_id)
    q0 = _joint_qpos(model, data, info.joints)  # [nu]
    for _ in range(100):
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert np.max(np.abs(data.qvel)) < 1.0, "robot drifts/oscillates while holding home"
    drift = np.abs(_joint_qpos(model, data, info.joints) - q0)  # [nu]
    assert drift.max() < 0.03, f"max |q - home| = {drift.max():.4f} at {info.joints[int(drift.argmax())]}"


def _tracking_joint(info) -> str:
    if "gripper" in info.joint_groups:
        return info.joint_groups["gripper"][0]
    index = info.joint_groups["index"]
    return index[1] if len(index) > 1 else index[0]


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_finger_joint_tracks_a_step_target(robot_id):
    info = ROBOTS.get(robot_id).info
    model = _model(robot_id)
    data, ctrl = _home(model, robot_id)
    joint = _tracking_joint(info)
    k = info.joints.index(joint)
    lo, hi = model.jnt_range[model.joint(joint).id]
    start = ctrl[k]
    target = start + 0.4 * (hi - lo) if hi - start > start - lo else start - 0.4 * (hi - lo)
    data.ctrl[k] = target
    for _ in range(int(round(1.0 / DT))):
        mujoco.mj_step(model, data)
    q = data.qpos[model.joint(joint).qposadr[0]]
    assert abs(q - target) < 0.05 * (hi - lo), f"{joint}: {q:.3f} after 1 s, target {target:.3f} from {start:.3f}"
    others = [i for i in range(model.nu) if i != k]
    drift = np.abs(_joint_qpos(model, data, info.joints)[others] - ctrl[others])
    assert drift.max() < 0.1, "other joints stay near their targets"


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_palm_site_z_points_out_of_the_palm(robot_id):
    """A ray from the palm site along its +z leaves the hand without hitting it; the reverse ray from 2 cm out
    along +z hits the palm within 3 cm."""
    info = ROBOTS.get(robot_id).info
    model = _model(robot_id)
    data, _ = _home(model, robot_id)
    site = model.site(info.palm_site).id
    origin = data.site_xpos[site].copy()  # [3]
    z = data.site_xmat[site].reshape(3, 3)[:, 2].copy()  # [3]
    floor = model.geom("test_floor").id
    geomid = np.array([-1], dtype=np.int32)
    mujoco.mj_ray(model, data, origin + 1e-3 * z, z, None, 1, -1, geomid)
    assert geomid[0] in (-1, floor), f"outward ray hits the robot's own geom {model.geom(geomid[0]).name}"
    dist = mujoco.mj_ray(model, data, origin + 0.02 * z, -z, None, 1, -1, geomid)
    assert geomid[0] not in (-1, floor) and dist < 0.05
    palm_bodies = {model.body(b).id for b in info.contact_bodies["palm"]}
    assert model.geom_bodyid[geomid[0]] in palm_bodies, "the reverse ray hits the palm body"


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_attaches_under_robot_prefix(robot_id):
    """The scene builder attaches the spec under ``robot/`` at a mount frame; meshes still resolve and the
    kinematics are unchanged."""
    info = ROBOTS.get(robot_id).info
    scene = mujoco.MjSpec()
    scene.meshdir = "/nonexistent-meshdir"
    frame = scene.worldbody.add_frame(pos=list(info.default_base_pos), quat=list(info.default_base_quat))
    scene.attach(ROBOTS.get(robot_id).build(), frame=frame, prefix="robot/")
    attached = scene.compile()
    alone = _model(robot_id)
    assert (attached.nq, attached.nu, attached.nbody) == (alone.nq, alone.nu, alone.nbody - 0)
    for joint in info.joints:
        np.testing.assert_allclose(attached.joint("robot/" + joint).range, alone.joint(joint).range)


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_home_pose_palm_down_fingers_forward(robot_id):
    """At home (mount at identity) the palm faces down and the fingertips lie ahead (+x) of the palm site."""
    info = ROBOTS.get(robot_id).info
    model = _model(robot_id)
    data, _ = _home(model, robot_id)
    site = model.site(info.palm_site).id
    z = data.site_xmat[site].reshape(3, 3)[:, 2]
    assert z[2] < -0.9, f"palm normal at home is {z}"
    tips = np.array([data.site_xpos[model.site(s).id] for s in info.fingertip_sites.values()])  # [F, 3]
    assert data.site_xpos[site][2] > 0.1, "hand starts above the table top (z = 0)"
    assert np.all(tips[:, 2] > 0.05)
    if "gripper" not in info.joint_groups:
        assert tips[1:, 0].mean() > data.site_xpos[site][0] + 0.03, "fingers point along +x"


@pytest.mark.parametrize("robot_id", [r for r in ROBOT_IDS if ROBOTS.get(r).info.coupled_joints])
def test_coupled_joints_follow_their_driver(robot_id):
    info = ROBOTS.get(robot_id).info
    model = _model(robot_id)
    data, ctrl = _home(model, robot_id)
    for driver in set(info.coupled_joints.values()):
        k = info.joints.index(driver)
        lo, hi = model.jnt_range[model.joint(driver).id]
        data.ctrl[k] = lo + 0.6 * (hi - lo)
    for _ in range(120):
        mujoco.mj_step(model, data)
    for passive, driver in info.coupled_joints.items():
        qp = data.qpos[model.joint(passive).qposadr[0]]
        qd = data.qpos[model.joint(driver).qposadr[0]]
        assert qd > 0.3 * abs(model.jnt_range[model.joint(driver).id]).max()
        assert abs(qp - qd) < 0.2 * abs(qd), f"{passive}={qp:.3f} does not follow {driver}={qd:.3f}"
