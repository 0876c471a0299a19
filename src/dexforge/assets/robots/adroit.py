"""Adroit hand (24 DoF Shadow-hand kinematics, all joints actuated) with its arm-positioning joints, extracted
from gymnasium-robotics' ``adroit_relocate.xml`` (table, ball, target, mocap, cameras, lights and sensors
dropped).

Changes to the package model, all to meet the robot contract:

* the forearm (which carries the six positioning joints ``ARTx/ARTy/ARTz`` slides and ``ARRx/ARRy/ARRz``
  hinges) hangs from a new fixed ``mount`` body, rotated so the hand points along +x with the palm down;
  the forearm sits 0.2 m above the mount, as in the relocate scene;
* the positioning actuators of the package are ``general`` actuators with gain 500 and bias -200 (ctrl is
  not a joint position); they are replaced by position servos (ctrl = joint value); the hand's 24
  position servos (kp 1, wrist kp 10) are kept, with ``ctrlrange`` clipped to the joint ranges;
* the forearm and hand bodies are gravity-compensated (the package instead relies on stiff gains).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco

from dexforge.assets.robots import ROBOTS
from dexforge.assets.robots._mjcf import (
    absolutize_meshes,
    find_body,
    gymnasium_robotics_assets,
    new_root,
    position_actuator,
    section,
    set_gravcomp,
    strip_attribute,
    to_spec,
)
from dexforge.assets.robots.base import RobotAsset, RobotInfo
from dexforge.assets.robots.shadow import CONTACT_BODIES, FINGERTIP_SITES, PALM_SITE

ARM_JOINTS = ("ARTx", "ARTy", "ARTz", "ARRx", "ARRy", "ARRz")
FINGER_JOINTS: dict[str, tuple[str, ...]] = {
    "thumb": ("THJ4", "THJ3", "THJ2", "THJ1", "THJ0"),
    "index": ("FFJ3", "FFJ2", "FFJ1", "FFJ0"),
    "middle": ("MFJ3", "MFJ2", "MFJ1", "MFJ0"),
    "ring": ("RFJ3", "RFJ2", "RFJ1", "RFJ0"),
    "little": ("LFJ4", "LFJ3", "LFJ2", "LFJ1", "LFJ0"),
}
WRIST_JOINTS = ("WRJ1", "WRJ0")
HAND_JOINTS = WRIST_JOINTS + tuple(j for f in ("index", "middle", "ring", "little", "thumb") for j in FINGER_JOINTS[f])
"""The package's hand actuator order (wrist, FF, MF, RF, LF, TH)."""
_ARM_KP = {"ARTx": 2000.0, "ARTy": 2000.0, "ARTz": 2000.0, "ARRx": 400.0, "ARRy": 400.0, "ARRz": 400.0}
_KEEP_MATERIALS = ("MatColl", "MatViz")


def adroit_part() -> ET.Element:
    assets = gymnasium_robotics_assets() / "adroit_hand"
    scene = ET.parse(assets / "adroit_relocate.xml").getroot()
    shared = ET.parse(assets / "adroit_assets.xml").getroot()
    hand_model = ET.parse(assets / "adroit_model.xml").getroot()

    forearm = next(b for b in scene.find("worldbody").findall("body") if b.get("name") == "forearm")
    include = forearm.find("include")
    idx = list(forearm).index(include)
    forearm.remove(include)
    for offset, el in enumerate(list(hand_model)):
        forearm.insert(idx + offset, el)

    root = new_root("adroit")
    for tag in ("default", "contact", "tendon"):
        src = shared.find(tag)
        dst = section(root, tag)
        for el in list(src):
            dst.append(el)
    asset = section(root, "asset")
    for el in shared.find("asset"):
        if el.tag == "mesh" or (el.tag == "material" and el.get("name") in _KEEP_MATERIALS):
            asset.append(el)

    forearm.set("pos", "0 0 0.2")
    # forearm z -> +x (fingers forward), forearm y -> +z (ARTy lifts), palm normal (-y) -> -z.
    forearm.set("quat", "0.5 0.5 0.5 0.5")
    forearm.attrib.pop("euler", None)
    wb = section(root, "worldbody")
    mount = ET.SubElement(wb, "body", name="mount")
    mount.append(forearm)
    set_gravcomp(forearm)
    strip_attribute(root, "user")
    absolutize_meshes(root, assets / "resources" / "meshes")

    ranges = {j.get("name"): [float(v) for v in j.get("range").split()] for j in forearm.iter("joint")}
    for joint in ARM_JOINTS:
        position_actuator(root, f"A_{joint}", joint, _ARM_KP[joint], ranges[joint])
    act = section(root, "actuator")
    for el in shared.find("actuator"):
        el.set("ctrlrange", " ".join(f"{v:.6g}" for v in ranges[el.get("joint")]))
        act.append(el)

    palm = find_body(root, "palm")
    ET.SubElement(palm, "site", name=PALM_SITE, pos="0.011 -0.012 0.04", quat="0.707107 0.707107 0 0",
                  size="0.008", rgba="0.9 0.2 0.2 0.5", group="3")
    return root


def build_adroit() -> mujoco.MjSpec:
    return to_spec(adroit_part())


def _groups() -> dict[str, tuple[str, ...]]:
    groups = {"arm": ARM_JOINTS, "hand": HAND_JOINTS, "wrist": WRIST_JOINTS, "wrist_lift": ("ARTy",)}
    groups.update(FINGER_JOINTS)
    return groups


ADROIT_INFO = RobotInfo(
    id="adroit",
    description="Adroit hand (24 actuated joints) on its 6 arm-positioning joints (3 slides, 3 hinges)",
    joints=ARM_JOINTS + HAND_JOINTS,
    actuators=tuple(f"A_{j}" for j in ARM_JOINTS + HAND_JOINTS),
    joint_groups=_groups(),
    fingertip_sites=dict(FINGERTIP_SITES),
    palm_site=PALM_SITE,
    contact_bodies=dict(CONTACT_BODIES),
    home_qpos={"THJ4": 0.3, "THJ3": 0.2, "FFJ2": 0.1, "MFJ2": 0.1, "RFJ2": 0.1, "LFJ2": 0.1},
    ee_site=PALM_SITE,
    solver={"integrator": "implicitfast", "cone": "elliptic", "impratio": 10},
    source="gymnasium-robotics 1.4.2, envs/assets/adroit_hand (ADROIT model by Vikash Kumar, DAPG)",
    license="gymnasium-robotics: MIT; ADROIT model files: Apache-2.0, Copyright Vikash Kumar (file headers)",
)

ROBOTS.register("adroit", RobotAsset(info=ADROIT_INFO, build=build_adroit))
