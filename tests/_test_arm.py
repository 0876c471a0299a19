"""A small 6-DoF arm with a two-finger slide gripper, registered only for the planning/dataset tests.

The real arm robots (``ur10e_shadow``, ``franka_leap``, ``franka_gripper``) are authored elsewhere; the tests
also run on them when they are registered. This one is light (gravity-compensated links, stiff position
actuators) so it tracks joint targets closely, and small enough to compile in milliseconds.
"""

from __future__ import annotations

import contextlib

import mujoco

from dexforge.assets.robots import ROBOTS, RobotAsset, RobotInfo

TEST_ARM_ID = "_test_arm6"
ARM_JOINTS = ("j1", "j2", "j3", "j4", "j5", "j6")
HAND_JOINTS = ("f1", "f2")
PI = 3.14159


def _build() -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.compiler.autolimits = True
    spec.compiler.degree = False
    cap = mujoco.mjtGeom.mjGEOM_CAPSULE
    box = mujoco.mjtGeom.mjGEOM_BOX
    base = spec.worldbody.add_body(name="base")
    base.add_geom(name="base_g", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.07, 0.05, 0], pos=[0, 0, 0.05])

    def link(parent, name, pos, axis, rng, geom_to, radius):
        b = parent.add_body(name=name, pos=pos, gravcomp=1.0)
        b.add_joint(name=name.replace("link", "j"), axis=axis, range=rng, damping=8.0, armature=0.05)
        if geom_to is not None:
            b.add_geom(name=f"{name}_g", type=cap, fromto=[0, 0, 0, *geom_to], size=[radius, 0, 0], density=300)
        return b

    l1 = link(base, "link1", [0, 0, 0.1], [0, 0, 1], [-PI, PI], [0, 0, 0.1], 0.05)
    l2 = link(l1, "link2", [0, 0, 0.12], [0, 1, 0], [-2.0, 2.0], [0, 0, 0.45], 0.045)
    l3 = link(l2, "link3", [0, 0, 0.45], [0, 1, 0], [-2.8, 2.8], [0, 0, 0.4], 0.04)
    l4 = link(l3, "link4", [0, 0, 0.4], [0, 1, 0], [-PI, PI], [0, 0, 0.07], 0.035)
    l5 = link(l4, "link5", [0, 0, 0.08], [0, 0, 1], [-PI, PI], [0, 0, 0.02], 0.03)
    l6 = link(l5, "link6", [0, 0, 0.03], [0, 1, 0], [-2.5, 2.5], [0, 0, 0.03], 0.03)
    palm = l6.add_body(name="palm", pos=[0, 0, 0.06], gravcomp=1.0)
    palm.add_geom(name="palm_g", type=box, size=[0.035, 0.045, 0.012], density=300)
    palm.add_site(name="palm_site", pos=[0, 0, 0.012], size=[0.005, 0, 0])
    for i, sign in ((1, 1.0), (2, -1.0)):
        f = palm.add_body(name=f"finger{i}", pos=[0, sign * 0.035, 0.012], gravcomp=1.0)
        f.add_joint(name=f"f{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, -sign, 0], range=[0, 0.025], damping=2.0)
        f.add_geom(name=f"finger{i}_g", type=box, size=[0.012, 0.006, 0.025], pos=[0, 0, 0.025], density=300)
        f.add_site(name=f"tip{i}", pos=[0, 0, 0.05], size=[0.004, 0, 0])
    for b1, b2 in (("base", "link1"), ("link4", "link6"), ("link5", "palm"), ("link4", "link5")):
        spec.add_exclude(bodyname1=b1, bodyname2=b2)
    for j in ARM_JOINTS:
        a = spec.add_actuator(name=f"a_{j}", target=j, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.set_to_position(kp=400.0)
        a.ctrlrange = [-PI, PI]
    for j in HAND_JOINTS:
        a = spec.add_actuator(name=f"a_{j}", target=j, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.set_to_position(kp=50.0)
        a.ctrlrange = [0, 0.025]
    return spec


INFO = RobotInfo(
    id=TEST_ARM_ID,
    description="test-only 6-DoF arm with a two-finger slide gripper",
    joints=ARM_JOINTS + HAND_JOINTS,
    actuators=tuple(f"a_{j}" for j in ARM_JOINTS + HAND_JOINTS),
    joint_groups={"arm": ARM_JOINTS, "hand": HAND_JOINTS, "thumb": ("f1",), "index": ("f2",)},
    fingertip_sites={"thumb": "tip1", "index": "tip2"},
    palm_site="palm_site",
    contact_bodies={"th": ("finger1",), "ff": ("finger2",), "palm": ("palm",)},
    home_qpos={"j2": 0.3, "j3": 1.3, "j4": 1.5},
    ee_site="palm_site",
    solver={"integrator": "implicitfast"},
    source="tests (dexforge)",
    license="Apache-2.0",
)


@contextlib.contextmanager
def registered_test_arm():
    """Register the test arm for the duration of the block (the global registry is left as found)."""
    added = TEST_ARM_ID not in ROBOTS
    if added:
        ROBOTS.register(TEST_ARM_ID, RobotAsset(info=INFO, build=_build))
    try:
        yield TEST_ARM_ID
    finally:
        if added:
            ROBOTS._entries.pop(TEST_ARM_ID, None)
