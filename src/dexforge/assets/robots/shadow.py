"""Shadow Dexterous Hand, from the MJCF shipped in gymnasium-robotics (``envs/assets/hand``).

What is kept: the forearm, wrist and hand bodies, their meshes and collision primitives, default classes,
tendons (the distal/middle coupling ``T_*J1c`` and the redundant joint-limit tendons), explicit contact
pairs and the 20 position actuators. What is dropped: sensors, floor, lights, textures, ``user`` data and
the ``robot0:`` name prefix. What is added: a palm site, fingertip sites are the package's ``S_*tip`` sites.

The distal joints ``FFJ0``/``MFJ0``/``RFJ0``/``LFJ0`` have no actuator: a fixed tendon keeps them equal
to the middle joint (``J1``) within ±0.001 rad·m, as in the package. They are reported in
:attr:`RobotInfo.coupled_joints`, not in ``joints`` or the joint groups.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco

from dexforge.assets.robots import ROBOTS
from dexforge.assets.robots._mjcf import (
    BASE_JOINTS,
    absolutize_meshes,
    add_floating_base,
    find_body,
    gymnasium_robotics_assets,
    new_root,
    section,
    strip_attribute,
    to_spec,
)
from dexforge.assets.robots.base import RobotAsset, RobotInfo

SOURCE = "gymnasium-robotics 1.4.2, envs/assets/hand (OpenAI's Shadow hand model, based on Shadow Robot's sr_description)"
LICENSE = (
    "gymnasium-robotics: MIT; Shadow hand model: Apache-2.0 (C) Vikash Kumar, per gymnasium_robotics/envs/assets/"
    "LICENSE.md"
)

FINGER_JOINTS: dict[str, tuple[str, ...]] = {
    "thumb": ("THJ4", "THJ3", "THJ2", "THJ1", "THJ0"),
    "index": ("FFJ3", "FFJ2", "FFJ1"),
    "middle": ("MFJ3", "MFJ2", "MFJ1"),
    "ring": ("RFJ3", "RFJ2", "RFJ1"),
    "little": ("LFJ4", "LFJ3", "LFJ2", "LFJ1"),
}
"""Actuated joints per finger (the package's actuator order within a finger)."""
WRIST_JOINTS = ("WRJ1", "WRJ0")
COUPLED = {"FFJ0": "FFJ1", "MFJ0": "MFJ1", "RFJ0": "RFJ1", "LFJ0": "LFJ1"}
HAND_JOINTS: tuple[str, ...] = WRIST_JOINTS + tuple(
    j for f in ("index", "middle", "ring", "little", "thumb") for j in FINGER_JOINTS[f]
)
"""Actuated hand joints in the package's actuator order (wrist, FF, MF, RF, LF, TH)."""
HAND_ACTUATORS = tuple(f"A_{j}" for j in HAND_JOINTS)
FINGERTIP_SITES = {"thumb": "S_thtip", "index": "S_fftip", "middle": "S_mftip", "ring": "S_rftip", "little": "S_lftip"}
CONTACT_BODIES: dict[str, tuple[str, ...]] = {
    "th": ("thdistal", "thmiddle"),
    "ff": ("ffdistal", "ffmiddle"),
    "mf": ("mfdistal", "mfmiddle"),
    "rf": ("rfdistal", "rfmiddle"),
    "lf": ("lfdistal", "lfmiddle"),
    "palm": ("palm",),
}
PALM_SITE = "palm_site"
ROOT_BODY = "hand_mount"
HAND_HOME: dict[str, float] = {"THJ4": 0.3, "THJ3": 0.2, "FFJ2": 0.1, "MFJ2": 0.1, "RFJ2": 0.1, "LFJ2": 0.1}
"""Open hand, fingers slightly flexed, thumb a little abducted (all within the joint ranges)."""
SOLVER: dict[str, float | str] = {"integrator": "implicitfast", "cone": "elliptic", "impratio": 10}

# Palm centre in the hand_mount frame (forearm 0.01 in y, wrist +0.256, palm +0.034, palm box centre).
_PALM_CENTRE = (0.011, -0.002, 0.33)


def shadow_hand_part() -> ET.Element:
    """The Shadow hand (forearm, wrist, hand) as an MJCF tree with one root body ``hand_mount`` at the origin,
    forearm along +z, palm facing -y. Names are those of the package without ``robot0:``."""
    assets = gymnasium_robotics_assets()
    hand_dir = assets / "hand"
    robot = ET.parse(hand_dir / "robot.xml").getroot()
    shared = ET.parse(hand_dir / "shared.xml").getroot()
    shared_asset = ET.parse(hand_dir / "shared_asset.xml").getroot()

    root = new_root("shadow_hand")
    for child in shared:
        if child.tag in ("default", "contact", "tendon", "actuator"):
            dst = section(root, child.tag)
            for el in list(child):
                dst.append(el)
    asset = section(root, "asset")
    for el in shared_asset:
        if el.tag == "mesh" or (el.tag == "material" and el.get("name") in ("robot0:MatColl", "robot0:MatViz")):
            asset.append(el)
    wb = section(root, "worldbody")
    for body in robot.findall("body"):
        wb.append(body)

    # Drop the package's name prefix: serialise, rename, re-parse (names only appear in name/reference attrs).
    root = ET.fromstring(ET.tostring(root, encoding="unicode").replace("robot0:", ""))
    strip_attribute(root, "user")
    absolutize_meshes(root, assets / "stls" / "hand")

    mount = find_body(root, "hand mount")
    mount.set("name", ROOT_BODY)
    mount.set("pos", "0 0 0")
    mount.attrib.pop("euler", None)
    palm = find_body(root, "palm")
    # z of the site = -y of the palm body (the palm's outward normal); at the palm surface centre.
    ET.SubElement(palm, "site", name=PALM_SITE, pos="0.011 -0.012 0.04", quat="0.707107 0.707107 0 0",
                  size="0.008", rgba="0.9 0.2 0.2 0.5", group="3")
    return root


def build_shadow_hand() -> mujoco.MjSpec:
    """Fixed-base Shadow hand (no floating base), mainly for composition and debugging."""
    return to_spec(shadow_hand_part())


def build_shadow_floating() -> mujoco.MjSpec:
    root = shadow_hand_part()
    # Hand frame -> base frame: forearm z -> +x (fingers forward), palm normal (-y) -> -z (down).
    q = (0.5, 0.5, 0.5, 0.5)
    c = _PALM_CENTRE
    add_floating_base(root, hand_pos=(-c[2], -c[0], -c[1]), hand_quat=q, slide_kp=2000.0, hinge_kp=400.0)
    return to_spec(root)


def _groups(arm: tuple[str, ...], lift: str) -> dict[str, tuple[str, ...]]:
    groups = {"arm": arm, "hand": HAND_JOINTS, "wrist": WRIST_JOINTS, "wrist_lift": (lift,)}
    groups.update(FINGER_JOINTS)
    return groups


SHADOW_INFO = RobotInfo(
    id="shadow",
    description="Shadow Dexterous Hand (24 joints, 20 actuated, 4 tendon-coupled distal joints) on an actuated "
    "6-DoF floating base",
    joints=BASE_JOINTS + HAND_JOINTS,
    actuators=tuple(f"a_{j}" for j in BASE_JOINTS) + HAND_ACTUATORS,
    joint_groups=_groups(BASE_JOINTS, "base_z"),
    fingertip_sites=dict(FINGERTIP_SITES),
    palm_site=PALM_SITE,
    contact_bodies=dict(CONTACT_BODIES),
    home_qpos={"base_x": 0.35, "base_z": 0.25, **HAND_HOME},
    floating=True,
    ee_site=PALM_SITE,
    solver=dict(SOLVER),
    source=SOURCE + "; floating base added here",
    license=LICENSE,
    coupled_joints=dict(COUPLED),
)

ROBOTS.register("shadow", RobotAsset(info=SHADOW_INFO, build=build_shadow_floating))

__all__ = ["SHADOW_INFO", "build_shadow_floating", "build_shadow_hand", "shadow_hand_part"]
