"""Small MJCF (XML) helpers shared by the robot builders.

Robots are assembled as XML element trees and parsed once with ``mujoco.MjSpec.from_string``. Composition
(hand on an arm) happens at the XML level (:func:`graft`) rather than with ``MjSpec.attach``, because
attaching with an empty prefix (needed to keep names unprefixed) makes MuJoCo warn on every compile.
Mesh ``file`` attributes are made absolute, so the spec compiles wherever it is attached.
"""

from __future__ import annotations

import importlib.util
import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from pathlib import Path

import mujoco

from dexforge.errors import AssetError

SECTIONS = ("compiler", "default", "asset", "worldbody", "contact", "equality", "tendon", "actuator")
"""Top-level MJCF sections, in the order they are emitted."""


def fmt(values: Iterable[float]) -> str:
    """Space-separated floats for an XML attribute."""
    return " ".join(f"{float(v):.6g}" for v in values)


def gymnasium_robotics_assets() -> Path:
    """Folder ``gymnasium_robotics/envs/assets`` of the installed package (located without importing it)."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise AssetError(
            "gymnasium-robotics is not installed; it ships the Shadow hand, Adroit and Franka models: "
            "pip install gymnasium-robotics==1.4.2"
        )
    path = Path(next(iter(spec.submodule_search_locations))) / "envs" / "assets"
    if not path.is_dir():
        raise AssetError(f"gymnasium-robotics assets folder not found at {path}; reinstall gymnasium-robotics")
    return path


def new_root(model: str) -> ET.Element:
    """An empty ``<mujoco>`` element with radian angles and the standard sections."""
    root = ET.Element("mujoco", model=model)
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    for tag in SECTIONS[1:]:
        ET.SubElement(root, tag)
    return root


def section(root: ET.Element, tag: str) -> ET.Element:
    """The (unique) top-level section ``tag`` of ``root``, created if missing."""
    found = root.find(tag)
    if found is None:
        found = ET.SubElement(root, tag)
    return found


def absolutize_meshes(root: ET.Element, meshdir: Path) -> None:
    """Rewrite every ``<mesh file=...>`` under ``root`` to an absolute path below ``meshdir``."""
    for mesh in root.iter("mesh"):
        file = mesh.get("file")
        if file is not None and not Path(file).is_absolute():
            mesh.set("file", str((meshdir / file).resolve()))


def strip_attribute(root: ET.Element, attribute: str) -> None:
    """Remove ``attribute`` from every element (e.g. legacy ``user`` data)."""
    for el in root.iter():
        el.attrib.pop(attribute, None)


def find_body(root: ET.Element, name: str) -> ET.Element:
    for body in root.iter("body"):
        if body.get("name") == name:
            return body
    raise AssetError(f"body '{name}' not found while assembling a robot model")


def remove_elements(root: ET.Element, predicate) -> int:
    """Delete every element for which ``predicate(el)`` is true; returns how many were removed."""
    removed = 0
    for parent in list(root.iter()):
        for child in list(parent):
            if predicate(child):
                parent.remove(child)
                removed += 1
    return removed


def set_gravcomp(body: ET.Element) -> None:
    """Gravity-compensate ``body`` and all bodies below it (an arm's or floating base's controller would)."""
    for b in body.iter("body"):
        b.set("gravcomp", "1")


def graft(dst: ET.Element, src: ET.Element, parent_body: str, pos: Sequence[float], quat: Sequence[float]) -> None:
    """Move the root bodies of ``src`` under body ``parent_body`` of ``dst`` (at ``pos``/``quat``), and merge
    the non-tree sections (defaults, assets, contacts, equalities, tendons, actuators). Default classes of the
    two parts must have distinct names and ``src``'s root default must not set attributes."""
    parent = find_body(dst, parent_body)
    for body in section(src, "worldbody").findall("body"):
        wrapper = ET.SubElement(parent, "frame", pos=fmt(pos), quat=fmt(quat))
        wrapper.append(body)
    for tag in SECTIONS[1:]:
        if tag == "worldbody":
            continue
        src_sec = src.find(tag)
        if src_sec is None:
            continue
        dst_sec = section(dst, tag)
        for child in list(src_sec):
            dst_sec.append(child)


def position_actuator(
    root: ET.Element,
    name: str,
    joint: str,
    kp: float,
    ctrlrange: Sequence[float],
    *,
    dampratio: float | None = 1.0,
    kv: float | None = None,
    forcerange: Sequence[float] | None = None,
) -> ET.Element:
    """Append a ``<position>`` actuator on ``joint`` (ctrl = target joint value)."""
    attrs = {"name": name, "joint": joint, "kp": f"{kp:.6g}", "ctrlrange": fmt(ctrlrange)}
    if kv is not None:
        attrs["kv"] = f"{kv:.6g}"
    elif dampratio is not None:
        attrs["dampratio"] = f"{dampratio:.6g}"
    if forcerange is not None:
        attrs["forcerange"] = fmt(forcerange)
    return ET.SubElement(section(root, "actuator"), "position", attrs)


BASE_JOINTS = ("base_x", "base_y", "base_z", "base_roll", "base_pitch", "base_yaw")
"""Joint names of the actuated 6-DoF floating base (3 slides, then hinges about x, y, z)."""


def add_floating_base(
    root: ET.Element,
    hand_pos: Sequence[float],
    hand_quat: Sequence[float],
    *,
    slide_range: Sequence[Sequence[float]] = ((-0.4, 1.4), (-0.7, 0.7), (-0.1, 0.9)),
    hinge_range: float = math.pi,
    slide_kp: float = 2000.0,
    hinge_kp: float = 300.0,
) -> None:
    """Wrap the single root body of ``root`` in ``mount`` -> ``floating_base`` (3 slides + 3 hinges, each with a
    position actuator, prepended to the actuator list). ``hand_pos``/``hand_quat`` place the hand in the base
    frame; choose them so the base origin is the palm centre. Bodies are gravity-compensated."""
    wb = section(root, "worldbody")
    bodies = wb.findall("body")
    if len(bodies) != 1:
        raise AssetError(f"floating base expects exactly one root body, got {len(bodies)}")
    hand = bodies[0]
    wb.remove(hand)
    mount = ET.SubElement(wb, "body", name="mount")
    base = ET.SubElement(mount, "body", name="floating_base")
    ET.SubElement(base, "inertial", pos="0 0 0", mass="0.05", diaginertia="1e-4 1e-4 1e-4")
    axes = ((1, 0, 0), (0, 1, 0), (0, 0, 1))
    for name, axis, rng in zip(BASE_JOINTS[:3], axes, slide_range, strict=True):
        ET.SubElement(base, "joint", name=name, type="slide", axis=fmt(axis), range=fmt(rng), damping="5",
                      armature="0.1")
    for name, axis in zip(BASE_JOINTS[3:], axes, strict=True):
        ET.SubElement(base, "joint", name=name, type="hinge", axis=fmt(axis), range=fmt((-hinge_range, hinge_range)),
                      damping="1", armature="0.01")
    frame = ET.SubElement(base, "frame", pos=fmt(hand_pos), quat=fmt(hand_quat))
    frame.append(hand)
    set_gravcomp(base)
    act = section(root, "actuator")
    existing = list(act)
    for child in existing:
        act.remove(child)
    for name, rng in zip(BASE_JOINTS[:3], slide_range, strict=True):
        position_actuator(root, f"a_{name}", name, slide_kp, rng)
    for name in BASE_JOINTS[3:]:
        position_actuator(root, f"a_{name}", name, hinge_kp, (-hinge_range, hinge_range))
    for child in existing:
        act.append(child)


def exclude_pairs(root: ET.Element, bodies: Sequence[str], others: Sequence[str] | None = None) -> None:
    """Exclude contacts between every pair of ``bodies`` (or between ``bodies`` and ``others``)."""
    contact = section(root, "contact")
    if others is None:
        pairs = [(a, b) for i, a in enumerate(bodies) for b in bodies[i + 1 :]]
    else:
        pairs = [(a, b) for a in bodies for b in others if a != b]
    for a, b in pairs:
        ET.SubElement(contact, "exclude", body1=a, body2=b)


def to_spec(root: ET.Element) -> mujoco.MjSpec:
    """Parse the assembled tree into a fresh ``MjSpec`` (empty sections are dropped first)."""
    for tag in SECTIONS[1:]:
        sec = root.find(tag)
        if sec is not None and len(sec) == 0 and not sec.attrib and tag != "worldbody":
            root.remove(sec)
    xml = ET.tostring(root, encoding="unicode")
    try:
        return mujoco.MjSpec.from_string(xml)
    except Exception as exc:  # mujoco raises ValueError with the parser message
        raise AssetError(f"robot model '{root.get('model')}' failed to parse: {exc}") from exc
