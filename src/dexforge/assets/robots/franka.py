"""Franka Emika Panda, from gymnasium-robotics' Franka Kitchen assets (``kitchen_franka/franka_assets``):
the arm links, meshes and joint limits of the package, with

* ``franka_gripper``: its parallel gripper, moved into a ``panda_hand`` body; the two finger slides are
  coupled by an equality constraint and driven by one position actuator (``panda_finger_joint1``);
* ``franka_leap``: the gripper removed and the authored LEAP hand bolted to the flange (CoDex's embodiment).

Changes to the package model: position actuators are rewritten so ``ctrlrange`` equals the joint range
(the package's exceed them); joints get armature 0.1 (rotor inertia, for stability at 120 Hz); arm bodies
are gravity-compensated (as the real arm's controller does). Names drop the package's ``robot:``/``panda0_``
prefixes (``panda_link1``..., ``panda_joint1``...).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import mujoco

from dexforge.assets.robots import ROBOTS
from dexforge.assets.robots import leap as leap_mod
from dexforge.assets.robots._mjcf import (
    absolutize_meshes,
    exclude_pairs,
    find_body,
    fmt,
    graft,
    gymnasium_robotics_assets,
    new_root,
    position_actuator,
    section,
    set_gravcomp,
    to_spec,
)
from dexforge.assets.robots.base import RobotAsset, RobotInfo

SOURCE = (
    "gymnasium-robotics 1.4.2, envs/assets/kitchen_franka/franka_assets (adapted from vikashplus/franka, "
    "Apache-2.0)"
)
LICENSE = "gymnasium-robotics: MIT; Franka model files: Apache-2.0 (Vikash Kumar; kitchen scene (C) Google LLC)"

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
ARM_ACTUATORS = tuple(f"a_{j}" for j in ARM_JOINTS)
_ARM_KP = (870.0, 870.0, 870.0, 870.0, 120.0, 120.0, 120.0)
_ARM_FORCE = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
ARM_LINKS = tuple(f"panda_link{i}" for i in range(8))
FLANGE_BODY = "panda_link7"
FLANGE_Z = 0.107
_HAND_QUAT = (0.92388, 0.0, 0.0, -0.382683)
"""The package's hand orientation on the flange (-45 deg about z)."""
GRIPPER_JOINT = "panda_finger_joint1"
GRIPPER_FOLLOWER = "panda_finger_joint2"
ARM_HOME: dict[str, float] = {
    "panda_joint1": 0.0,
    "panda_joint2": -0.3,
    "panda_joint3": 0.0,
    "panda_joint4": -2.2,
    "panda_joint5": 0.0,
    "panda_joint6": 0.33,
    "panda_joint7": 0.0,
}
"""Flange pointing straight down about 0.45 m in front of the base (see ``docs/assets.md``)."""
SOLVER: dict[str, float | str] = {"integrator": "implicitfast", "cone": "elliptic", "impratio": 10}


def _rename(text: str) -> str:
    return text.replace("robot:panda0_", "panda_").replace("panda0_", "panda_")


def franka_part(with_gripper: bool) -> ET.Element:
    """The Panda arm (root body ``panda_link0``), optionally with the gripper in body ``panda_hand``."""
    fa = gymnasium_robotics_assets() / "kitchen_franka" / "franka_assets"
    chain = ET.fromstring(_rename((fa / "chain.xml").read_text()))
    assets = ET.fromstring((fa / "assets.xml").read_text())

    root = new_root("franka_gripper" if with_gripper else "franka")
    dst_default = section(root, "default")
    for el in assets.find("default"):
        if el.get("class") == "panda":
            dst_default.append(el)
    dst_asset = section(root, "asset")
    for el in assets.find("asset"):
        if el.tag == "mesh" and (with_gripper or not el.get("name", "").startswith(("hand", "finger"))):
            dst_asset.append(el)
    absolutize_meshes(root, fa / "meshes")
    link0 = chain.find("body")
    section(root, "worldbody").append(ET.Element("body", name="mount"))
    find_body(root, "mount").append(link0)
    for joint in link0.iter("joint"):
        joint.set("armature", "0.1")

    link7 = find_body(root, FLANGE_BODY)
    hand_parts = [el for el in list(link7) if el.tag in ("geom", "site", "body") and el.get("mesh") not in
                  ("link7_viz", "link7_col")]
    for el in hand_parts:
        link7.remove(el)
    if with_gripper:
        hand = ET.SubElement(link7, "body", name="panda_hand", pos=fmt((0, 0, FLANGE_Z)), quat=fmt(_HAND_QUAT))
        for el in hand_parts:
            if el.tag == "geom":
                el.attrib.pop("pos", None)
                el.attrib.pop("quat", None)
                hand.append(el)
            elif el.tag == "body":  # fingers: 0.1654 on the flange axis, same orientation as the hand
                el.set("pos", fmt((0, 0, 0.1654 - FLANGE_Z)))
                el.attrib.pop("quat", None)
                hand.append(el)
        ET.SubElement(hand, "site", name="palm_site", pos="0 0 0.066", size="0.008", rgba="0.9 0.2 0.2 0.5",
                      group="3")
        ET.SubElement(hand, "site", name="grip_site", pos="0 0 0.1034", size="0.008", rgba="0.2 0.2 0.9 0.5",
                      group="3")
        for finger, sign in (("panda_leftfinger", 1), ("panda_rightfinger", -1)):
            ET.SubElement(find_body(root, finger), "site", name=f"{finger}_tip", pos=fmt((0, sign * 0.006, 0.088)),
                          size="0.006", rgba="0.2 0.9 0.2 0.6", group="3")
        eq = section(root, "equality")
        ET.SubElement(eq, "joint", joint1=GRIPPER_FOLLOWER, joint2=GRIPPER_JOINT, polycoef="0 1 0 0 0",
                      solref="0.005 1")
    set_gravcomp(link0)

    ranges = {j.get("name"): [float(v) for v in j.get("range").split()] for j in link0.iter("joint")}
    for joint, act, kp, force in zip(ARM_JOINTS, ARM_ACTUATORS, _ARM_KP, _ARM_FORCE, strict=True):
        position_actuator(root, act, joint, kp, ranges[joint], dampratio=None, forcerange=(-force, force))
    if with_gripper:
        position_actuator(root, "a_gripper", GRIPPER_JOINT, 500.0, ranges[GRIPPER_JOINT], dampratio=None,
                          forcerange=(-70, 70))
    return root


def build_franka_gripper() -> mujoco.MjSpec:
    return to_spec(franka_part(with_gripper=True))


# LEAP on the flange: leap_base z along the flange z (palm faces away from the arm); rotated about z so that
# at the home pose the fingers point along the robot's +x.
_LEAP_ON_FLANGE_QUAT = (math.cos(-math.pi / 8), 0.0, 0.0, math.sin(-math.pi / 8))


def build_franka_leap() -> mujoco.MjSpec:
    root = franka_part(with_gripper=False)
    hand = leap_mod.leap_part()
    graft(root, hand, FLANGE_BODY, (0, 0, FLANGE_Z), _LEAP_ON_FLANGE_QUAT)
    exclude_pairs(root, ["panda_link5", "panda_link6"], [leap_mod.ROOT_BODY, "palm"])
    set_gravcomp(find_body(root, "mount"))
    return to_spec(root)


FRANKA_GRIPPER_INFO = RobotInfo(
    id="franka_gripper",
    description="Franka Emika Panda (7 DoF) with its parallel-jaw gripper (one coupled gripper DoF)",
    joints=ARM_JOINTS + (GRIPPER_JOINT,),
    actuators=ARM_ACTUATORS + ("a_gripper",),
    joint_groups={
        "arm": ARM_JOINTS,
        "hand": (GRIPPER_JOINT,),
        "gripper": (GRIPPER_JOINT,),
        "thumb": (GRIPPER_JOINT,),
        "index": (GRIPPER_JOINT,),
        "middle": (),
        "ring": (),
        "little": (),
        "wrist_lift": ("panda_joint2",),
    },
    fingertip_sites={"thumb": "panda_leftfinger_tip", "index": "panda_rightfinger_tip"},
    palm_site="palm_site",
    contact_bodies={
        "th": ("panda_leftfinger",),
        "ff": ("panda_rightfinger",),
        "mf": (),
        "rf": (),
        "lf": (),
        "palm": ("panda_hand",),
    },
    home_qpos={**ARM_HOME, GRIPPER_JOINT: 0.04, GRIPPER_FOLLOWER: 0.04},
    ee_site="grip_site",
    solver=dict(SOLVER),
    source=SOURCE,
    license=LICENSE,
    coupled_joints={GRIPPER_FOLLOWER: GRIPPER_JOINT},
)

FRANKA_LEAP_INFO = RobotInfo(
    id="franka_leap",
    description="LEAP hand (16 DoF) on a Franka Emika Panda (7 DoF), as in CoDex",
    joints=ARM_JOINTS + leap_mod.HAND_JOINTS,
    actuators=ARM_ACTUATORS + leap_mod.HAND_ACTUATORS,
    joint_groups={
        "arm": ARM_JOINTS,
        "hand": leap_mod.HAND_JOINTS,
        "wrist_lift": ("panda_joint2",),
        "little": (),
        **leap_mod.JOINTS_BY_FINGER,
    },
    fingertip_sites=dict(leap_mod.FINGERTIP_SITES),
    palm_site=leap_mod.PALM_SITE,
    contact_bodies=dict(leap_mod.CONTACT_BODIES),
    home_qpos={**ARM_HOME, **leap_mod.HAND_HOME},
    ee_site=leap_mod.PALM_SITE,
    solver=dict(leap_mod.SOLVER),
    source=f"arm: {SOURCE}; hand: {leap_mod.SOURCE}",
    license=f"arm: {LICENSE}; hand: {leap_mod.LICENSE}",
)

ROBOTS.register("franka_gripper", RobotAsset(info=FRANKA_GRIPPER_INFO, build=build_franka_gripper))
ROBOTS.register("franka_leap", RobotAsset(info=FRANKA_LEAP_INFO, build=build_franka_leap))
