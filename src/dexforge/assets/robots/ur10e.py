"""UR10e-class 6-DoF arm, MJCF authored here from Universal Robots' published standard DH parameters
(``robot_facts.md``), carrying the Shadow hand at its flange (GenDexHand's embodiment, ``ur10e_shadow``).

Kinematics are exact DH: body ``i+1`` sits at ``(a_i, 0, d_i)`` in body ``i`` rotated by ``alpha_i`` about x;
every joint turns about its body's z. The base is yawed by pi so that the zero pose stretches the arm along
+x (the robot faces +x). Geometry is approximate: the upper arm and forearm are capsules along the DH lines
(0.09 m and 0.075 m diameter), joints are cylinder housings; link masses are the published ones with
uniform-rod inertias. Self-collisions between arm links (and between the wrist and the hand's forearm)
are excluded; the arm collides with the environment.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import mujoco

from dexforge.assets.robots import ROBOTS
from dexforge.assets.robots import shadow as shadow_mod
from dexforge.assets.robots._mjcf import (
    exclude_pairs,
    find_body,
    fmt,
    graft,
    new_root,
    position_actuator,
    section,
    set_gravcomp,
    to_spec,
)
from dexforge.assets.robots.base import RobotAsset, RobotInfo

SOURCE = "authored here from Universal Robots' published UR10e DH parameters and link masses"
LICENSE = "Apache-2.0 (dexforge; MJCF authored from public kinematic facts, no third-party files)"

ARM_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
ARM_ACTUATORS = tuple(f"a_{j}" for j in ARM_JOINTS)
LINKS = ("ur_base", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link",
         "wrist_3_link", "ur_flange")
# Standard DH (a, d, alpha) per joint, joint range, link mass, actuator kp and torque limit (Nm).
_DH = (
    (0.0, 0.1807, math.pi / 2),
    (-0.6127, 0.0, 0.0),
    (-0.57155, 0.0, 0.0),
    (0.0, 0.17415, math.pi / 2),
    (0.0, 0.11985, -math.pi / 2),
    (0.0, 0.11655, 0.0),
)
_RANGE = (2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi)
_MASS = (7.369, 13.051, 3.989, 2.1, 1.98, 0.615)
_KP = (3000.0, 3000.0, 2000.0, 500.0, 500.0, 300.0)
_TORQUE = (330.0, 330.0, 150.0, 56.0, 56.0, 56.0)
_UPPER_R, _FORE_R, _HOUSING_R = 0.045, 0.0375, 0.06

ARM_HOME: dict[str, float] = {
    "shoulder_pan": -1.079,
    "shoulder_lift": -2.354,
    "elbow": 2.698,
    "wrist_1": -0.345,
    "wrist_2": 0.492,
    "wrist_3": 0.0,
}
"""Elbow-up IK solution putting the palm centre 0.65 m in front of the base, 0.3 m up, palm down, fingers
along +x (the pan is large because of the UR wrist's lateral offsets and the 0.33 m Shadow forearm)."""


def _rod_inertial(body: ET.Element, mass: float, a: tuple[float, float, float], b: tuple[float, float, float],
                  radius: float) -> None:
    """Uniform solid-cylinder inertia of ``mass`` between points ``a`` and ``b`` (axis-aligned segments)."""
    centre = [(x + y) / 2 for x, y in zip(a, b, strict=True)]
    length = math.dist(a, b)
    axial = 0.5 * mass * radius**2
    transverse = mass * (3 * radius**2 + length**2) / 12
    axis = max(range(3), key=lambda i: abs(b[i] - a[i])) if length > 0 else 2
    diag = [transverse] * 3
    diag[axis] = axial
    ET.SubElement(body, "inertial", pos=fmt(centre), mass=f"{mass:.6g}", diaginertia=fmt(diag))


def _capsule(body, name, a, b, r):
    ET.SubElement(body, "geom", name=name, type="capsule", fromto=fmt([*a, *b]), size=f"{r:.6g}",
                  rgba="0.55 0.6 0.65 1")


def _housing(body, name, centre, half_len, r):
    ET.SubElement(body, "geom", name=name, type="cylinder", pos=fmt(centre), size=f"{r:.6g} {half_len:.6g}",
                  rgba="0.2 0.35 0.55 1")


def ur10e_part() -> ET.Element:
    """The arm alone: root body ``mount``, flange body ``ur_flange`` (z out of the tool plate)."""
    root = new_root("ur10e")
    wb = section(root, "worldbody")
    mount = ET.SubElement(wb, "body", name="mount")
    base = ET.SubElement(mount, "body", name="ur_base", quat="0 0 0 1")
    _housing(base, "base_col", (0, 0, 0.04), 0.04, 0.075)
    parent = base
    pos, quat = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)
    for i, joint in enumerate(ARM_JOINTS):
        body = ET.SubElement(parent, "body", name=LINKS[i + 1], pos=fmt(pos), quat=fmt(quat))
        ET.SubElement(body, "joint", name=joint, axis="0 0 1", range=fmt((-_RANGE[i], _RANGE[i])), damping="2",
                      armature="0.5" if i < 3 else "0.1")
        a, d, alpha = _DH[i]
        if i == 0:
            _rod_inertial(body, _MASS[i], (0, 0, 0.09), (0, 0, d), 0.075)
            _housing(body, "shoulder_col", (0, 0, 0.13), 0.05, 0.075)
        elif i in (1, 2):
            r = _UPPER_R if i == 1 else _FORE_R
            _rod_inertial(body, _MASS[i], (0, 0, 0), (a, 0, 0), r)
            _capsule(body, f"{joint}_tube_col", (0, 0, 0), (a, 0, 0), r)
            _housing(body, f"{joint}_housing_col", (0, 0, 0), 0.07 if i == 1 else 0.055, _HOUSING_R + (0.015 if i == 1
                                                                                                    else 0.0))
        else:
            _rod_inertial(body, _MASS[i], (0, 0, -0.05), (0, 0, max(d, 0.05)), 0.045)
            _housing(body, f"{joint}_col", (0, 0, d / 2 if d else 0.0), max(d / 2, 0.05) - 0.005, 0.045)
        pos = (a, 0.0, d)
        quat = (math.cos(alpha / 2), math.sin(alpha / 2), 0.0, 0.0)
        parent = body
    flange = ET.SubElement(parent, "body", name="ur_flange", pos=fmt(pos), quat=fmt(quat))
    ET.SubElement(flange, "site", name="flange_site", size="0.01", group="3")
    exclude_pairs(root, list(LINKS[1:]))
    for i, joint in enumerate(ARM_JOINTS):
        position_actuator(root, ARM_ACTUATORS[i], joint, _KP[i], (-_RANGE[i], _RANGE[i]),
                          forcerange=(-_TORQUE[i], _TORQUE[i]))
    return root


def build_ur10e_shadow() -> mujoco.MjSpec:
    root = ur10e_part()
    hand = shadow_mod.shadow_hand_part()
    graft(root, hand, "ur_flange", (0, 0, 0), (1, 0, 0, 0))
    exclude_pairs(root, ["wrist_1_link", "wrist_2_link", "wrist_3_link", "ur_flange"],
                  [shadow_mod.ROOT_BODY, "forearm", "wrist"])
    set_gravcomp(find_body(root, "mount"))
    return to_spec(root)


UR10E_SHADOW_INFO = RobotInfo(
    id="ur10e_shadow",
    description="Shadow Dexterous Hand on a UR10e-class 6-DoF arm (GenDexHand's embodiment)",
    joints=ARM_JOINTS + shadow_mod.HAND_JOINTS,
    actuators=ARM_ACTUATORS + shadow_mod.HAND_ACTUATORS,
    joint_groups={
        "arm": ARM_JOINTS,
        "hand": shadow_mod.HAND_JOINTS,
        "wrist": shadow_mod.WRIST_JOINTS,
        "wrist_lift": ("shoulder_lift",),
        **shadow_mod.FINGER_JOINTS,
    },
    fingertip_sites=dict(shadow_mod.FINGERTIP_SITES),
    palm_site=shadow_mod.PALM_SITE,
    contact_bodies=dict(shadow_mod.CONTACT_BODIES),
    home_qpos={**ARM_HOME, **shadow_mod.HAND_HOME},
    ee_site=shadow_mod.PALM_SITE,
    solver=dict(shadow_mod.SOLVER),
    source=f"arm: {SOURCE}; hand: {shadow_mod.SOURCE}",
    license=f"arm: {LICENSE}; hand: {shadow_mod.LICENSE}",
    coupled_joints=dict(shadow_mod.COUPLED),
)

ROBOTS.register("ur10e_shadow", RobotAsset(info=UR10E_SHADOW_INFO, build=build_ur10e_shadow))
