"""LEAP hand (right, 16 DoF), MJCF authored here from the public kinematic facts in ``robot_facts.md``
(body offsets, joint axes and ranges of the published model; our own names and geometry).

Frames: the kinematic chain is exactly the published one (every joint about -z of its body). Geometry is
approximate: one box per link plus a capsule pad on each distal link, sized from the stated link extents.
Boxes are specified in the *palm* frame at the zero pose (fingers along palm +x, finger spread along palm
y, fingers curl towards palm -z, which is therefore the palm's outward normal) and converted into each
body's frame, so the collision shapes line up with the links whatever the body orientations are.

Hand frame (``leap_base``): the published hand base; the palm sits 0.1 m along its +z, facing +z. A mount
plate fills the gap to the palm's back, so the base can be bolted to an arm flange.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np

from dexforge.assets.robots import ROBOTS
from dexforge.assets.robots._mjcf import (
    BASE_JOINTS,
    add_floating_base,
    exclude_pairs,
    fmt,
    new_root,
    position_actuator,
    section,
    to_spec,
)
from dexforge.assets.robots.base import RobotAsset, RobotInfo
from dexforge.utils.quat import quat_conj, quat_mul
from dexforge.utils.quat import quat_rotate as _rotate

SOURCE = "authored here from public kinematic facts of the LEAP hand (Shaw et al. 2023; MuJoCo Menagerie leap_hand)"
LICENSE = "Apache-2.0 (dexforge; MJCF authored from public kinematic facts, no third-party files)"

_IDX_BASE_QUAT = (0.5, 0.5, 0.5, -0.5)
_FINGER_CHAIN = (
    # (suffix, pos in parent, quat in parent, joint suffix, range)
    ("base", None, _IDX_BASE_QUAT, "mcp", (-0.314, 2.23)),
    ("prox", (-0.0122, 0.0381, 0.0145), (0.5, -0.5, -0.5, 0.5), "rot", (-1.047, 1.047)),
    ("mid", (0.015, 0.0143, -0.013), (0.5, 0.5, -0.5, 0.5), "pip", (-0.506, 1.885)),
    ("dist", (0, -0.0361, 0.0002), (1, 0, 0, 0), "dip", (-0.366, 2.042)),
)
_FINGER_BASES = {"if": (-0.007, 0.023, -0.0187), "mf": (-0.0071, -0.0224, -0.0187), "rf": (-0.00709, -0.0678, -0.0187)}
_THUMB_CHAIN = (
    ("mc", (-0.0693, -0.0012, -0.0216), (0.7071068, 0, 0.7071068, 0), "cmc", (-0.349, 2.094)),
    ("base", (0, 0.0143, -0.013), (0.5, 0.5, -0.5, 0.5), "axl", (-0.349, 2.094)),
    ("prox", (0, 0.0145, -0.017), (0.7071068, -0.7071068, 0, 0), "mcp", (-0.47, 2.443)),
    ("dist", (0, 0.0466, 0.0002), (0, 0, 0, 1), "ipl", (-1.34, 1.88)),
)
PALM_POS = (0.0, 0.0, 0.1)
PALM_QUAT = (0.0, 1.0, 0.0, 0.0)


@dataclass(frozen=True)
class _Box:
    """An axis-aligned (in the palm frame) box: centre and half extents (m), mass (kg)."""

    centre: tuple[float, float, float]
    half: tuple[float, float, float]
    mass: float


# Finger link geometry in the palm frame for the index finger (y of the finger centre line = 0.0076);
# middle and ring are shifted along y with their bases. Distal pads are capsules along palm x.
_Y_INDEX = 0.0076
_FINGER_BOXES = {
    "base": _Box((0.016, 0.0, -0.013), (0.016, 0.012, 0.012), 0.040),
    "prox": _Box((0.039, 0.0, -0.016), (0.008, 0.012, 0.010), 0.030),
    "mid": _Box((0.064, 0.0, -0.0195), (0.017, 0.011, 0.010), 0.035),
    "dist": _Box((0.096, 0.0, -0.0195), (0.013, 0.011, 0.010), 0.022),
}
_FINGER_PAD = ((0.108, 0.0, -0.0205), (0.120, 0.0, -0.0205), 0.0105, 0.008)  # from, to, radius, mass
_FINGER_TIP = (0.127, 0.0, -0.0205)
_THUMB_BOXES = {
    "mc": _Box((-0.076, 0.004, -0.024), (0.011, 0.012, 0.010), 0.030),
    "base": _Box((-0.0823, 0.022, -0.020), (0.012, 0.009, 0.012), 0.035),
    "prox": _Box((-0.0823, 0.053, -0.021), (0.012, 0.022, 0.012), 0.040),
    "dist": _Box((-0.0823, 0.088, -0.021), (0.011, 0.011, 0.010), 0.039),
}
_THUMB_PAD = ((-0.0823, 0.098, -0.022), (-0.0823, 0.107, -0.022), 0.0105, 0.010)
_THUMB_TIP = (-0.0823, 0.115, -0.022)
_PALM_BOX = _Box((-0.0415, -0.037, -0.010), (0.0535, 0.055, 0.020), 0.12)
PALM_SITE_POS = (-0.035, -0.037, -0.031)

FINGERS = {"index": "if", "middle": "mf", "ring": "rf"}
JOINTS_BY_FINGER: dict[str, tuple[str, ...]] = {
    "index": ("if_mcp", "if_rot", "if_pip", "if_dip"),
    "middle": ("mf_mcp", "mf_rot", "mf_pip", "mf_dip"),
    "ring": ("rf_mcp", "rf_rot", "rf_pip", "rf_dip"),
    "thumb": ("th_cmc", "th_axl", "th_mcp", "th_ipl"),
}
HAND_JOINTS: tuple[str, ...] = tuple(j for f in ("index", "middle", "ring", "thumb") for j in JOINTS_BY_FINGER[f])
HAND_ACTUATORS = tuple(f"a_{j}" for j in HAND_JOINTS)
FINGERTIP_SITES = {"thumb": "th_tip", "index": "if_tip", "middle": "mf_tip", "ring": "rf_tip"}
CONTACT_BODIES: dict[str, tuple[str, ...]] = {
    "th": ("th_dist", "th_prox"),
    "ff": ("if_dist", "if_mid"),
    "mf": ("mf_dist", "mf_mid"),
    "rf": ("rf_dist", "rf_mid"),
    "lf": (),
    "palm": ("palm",),
}
PALM_SITE = "palm_site"
ROOT_BODY = "leap_base"
HAND_HOME: dict[str, float] = {
    "if_mcp": 0.2, "mf_mcp": 0.2, "rf_mcp": 0.2, "if_pip": 0.2, "mf_pip": 0.2, "rf_pip": 0.2,
    "th_cmc": 0.3, "th_axl": 0.3,
}
"""Open hand with slightly flexed fingers (within the joint ranges)."""
SOLVER: dict[str, float | str] = {"integrator": "implicitfast", "cone": "elliptic", "impratio": 100}
KP = 3.0
ARMATURE = 0.002


def _palm_poses(chain, first_pos) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pose (pos, quat) of each body of a chain in the palm frame at the zero configuration."""
    pos, quat = np.zeros(3), np.array([1.0, 0, 0, 0])
    poses = []
    for i, (_, p, q, _, _) in enumerate(chain):
        p = first_pos if i == 0 and p is None else p
        pos = pos + _rotate(quat, np.asarray(p, float))
        quat = quat_mul(quat, np.asarray(q, float))
        poses.append((pos, quat / np.linalg.norm(quat)))
    return poses


def _to_local(pose, point) -> np.ndarray:
    pos, quat = pose
    return _rotate(quat_conj(quat), np.asarray(point, float) - pos)


def _box_geom(parent: ET.Element, pose, box: _Box, dy: float, name: str, friction: str) -> None:
    centre = np.asarray(box.centre) + (0, dy, 0)
    ET.SubElement(parent, "geom", name=name, type="box", pos=fmt(_to_local(pose, centre)),
                  quat=fmt(quat_conj(pose[1])), size=fmt(box.half), mass=f"{box.mass:.6g}", friction=friction,
                  rgba="0.2 0.2 0.2 1")


def _pad_geom(parent: ET.Element, pose, pad, dy: float, name: str) -> None:
    a, b, radius, mass = pad
    a = _to_local(pose, np.asarray(a) + (0, dy, 0))
    b = _to_local(pose, np.asarray(b) + (0, dy, 0))
    ET.SubElement(parent, "geom", name=name, type="capsule", fromto=fmt([*a, *b]), size=f"{radius:.6g}",
                  mass=f"{mass:.6g}", friction="0.5", rgba="0.9 0.9 0.9 1")


def _chain(parent: ET.Element, prefix: str, chain, first_pos, boxes, pad, tip, dy: float) -> None:
    poses = _palm_poses(chain, first_pos)
    body = parent
    for i, ((suffix, p, q, jsuffix, rng), pose) in enumerate(zip(chain, poses, strict=True)):
        p = first_pos if i == 0 and p is None else p
        body = ET.SubElement(body, "body", name=f"{prefix}_{suffix}", pos=fmt(p), quat=fmt(q))
        ET.SubElement(body, "joint", name=f"{prefix}_{jsuffix}", axis="0 0 -1", range=fmt(rng), damping="0.03",
                      frictionloss="0.001", armature=f"{ARMATURE:.6g}")
        _box_geom(body, pose, boxes[suffix], dy, f"{prefix}_{suffix}_col", friction="0.2" if suffix != "dist" else "0.5")
        if suffix == "dist":
            _pad_geom(body, pose, pad, dy, f"{prefix}_pad")
            ET.SubElement(body, "site", name=f"{prefix}_tip", pos=fmt(_to_local(pose, np.asarray(tip) + (0, dy, 0))),
                          size="0.006", rgba="0.2 0.9 0.2 0.6", group="3")


def leap_part() -> ET.Element:
    """The LEAP hand as an MJCF tree with root body ``leap_base`` (no base joints)."""
    root = new_root("leap_hand")
    wb = section(root, "worldbody")
    base = ET.SubElement(wb, "body", name=ROOT_BODY)
    ET.SubElement(base, "geom", name="mount_plate", type="cylinder", pos="0 0 0.045", size="0.03 0.045",
                  mass="0.05", rgba="0.3 0.3 0.3 1")
    palm = ET.SubElement(base, "body", name="palm", pos=fmt(PALM_POS), quat=fmt(PALM_QUAT))
    ET.SubElement(palm, "geom", name="palm_col", type="box", pos=fmt(_PALM_BOX.centre), size=fmt(_PALM_BOX.half),
                  mass=f"{_PALM_BOX.mass:.6g}", friction="0.2", rgba="0.2 0.2 0.2 1")
    # z of the site = palm -z, the side the fingers curl towards.
    ET.SubElement(palm, "site", name=PALM_SITE, pos=fmt(PALM_SITE_POS), quat="0 1 0 0", size="0.008",
                  rgba="0.9 0.2 0.2 0.5", group="3")
    for prefix, first in _FINGER_BASES.items():
        dy = first[1] - _FINGER_BASES["if"][1] + _Y_INDEX
        _chain(palm, prefix, _FINGER_CHAIN, first, _FINGER_BOXES, _FINGER_PAD, _FINGER_TIP, dy)
    _chain(palm, "th", _THUMB_CHAIN, None, _THUMB_BOXES, _THUMB_PAD, _THUMB_TIP, 0.0)
    # Links that overlap the palm block by construction (motors sit inside the palm).
    exclude_pairs(root, ["palm"], ["if_prox", "mf_prox", "rf_prox", "th_base", "if_mid", "mf_mid", "rf_mid"])
    ranges = {f"{p}_{c[3]}": c[4] for p in _FINGER_BASES for c in _FINGER_CHAIN}
    ranges.update({f"th_{c[3]}": c[4] for c in _THUMB_CHAIN})
    for joint in HAND_JOINTS:
        position_actuator(root, f"a_{joint}", joint, KP, ranges[joint], forcerange=(-1.0, 1.0))
    return root


def build_leap_floating() -> mujoco.MjSpec:
    root = leap_part()
    # Base frame = world with the palm facing down: leap_base rotated 180 deg about x, so palm axes = world axes;
    # offset so the floating base origin is the palm centre.
    c = np.asarray(_PALM_BOX.centre)
    hand_pos = -(np.array([0.0, 0.0, -PALM_POS[2]]) + c)
    add_floating_base(root, hand_pos=hand_pos, hand_quat=(0, 1, 0, 0), slide_kp=1000.0, hinge_kp=50.0)
    return to_spec(root)


def _groups(arm: tuple[str, ...], lift: str) -> dict[str, tuple[str, ...]]:
    groups = {"arm": arm, "hand": HAND_JOINTS, "wrist_lift": (lift,), "little": ()}
    groups.update(JOINTS_BY_FINGER)
    return groups


LEAP_INFO = RobotInfo(
    id="leap",
    description="LEAP hand (right, 16 DoF, 4 fingers) on an actuated 6-DoF floating base",
    joints=BASE_JOINTS + HAND_JOINTS,
    actuators=tuple(f"a_{j}" for j in BASE_JOINTS) + HAND_ACTUATORS,
    joint_groups=_groups(BASE_JOINTS, "base_z"),
    fingertip_sites=dict(FINGERTIP_SITES),
    palm_site=PALM_SITE,
    contact_bodies=dict(CONTACT_BODIES),
    home_qpos={"base_x": 0.35, "base_z": 0.2, **HAND_HOME},
    floating=True,
    ee_site=PALM_SITE,
    solver=dict(SOLVER),
    source=SOURCE + "; floating base added here",
    license=LICENSE,
)

ROBOTS.register("leap", RobotAsset(info=LEAP_INFO, build=build_leap_floating))

__all__ = ["LEAP_INFO", "build_leap_floating", "leap_part"]
