"""Franka-kitchen items ``kitchen/<name>`` extracted from the MJCF shipped with gymnasium-robotics.

The item's asset/default file and body chain are spliced into one MJCF string (mesh and texture paths made
absolute), loaded with ``MjSpec.from_string`` and wrapped in a ``root`` body whose origin is the bottom
centre of the item's collision geometry, rotated so the item's front faces -x. Original joint names are
kept; a handle body (``<joint>_handle`` style names below) with a ``<handle>_site`` site is added at each
original grasp site. ``kitchen/oven`` is the stove top of the kitchen's oven with its four burner knobs moved
from the wall panel onto a front control strip (the full 1.6 m oven is not table-top sized); the knob bodies,
joints and meshes are the original ones.

Source: gymnasium-robotics ``envs/assets/kitchen_franka/kitchen_assets`` (Copyright 2020 Google LLC,
Apache-2.0; adept_models by Vikash Kumar).
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

import mujoco

from dexforge.assets.objects import OBJECTS
from dexforge.assets.objects._procedural import check_scale, recentre, scaled_info
from dexforge.assets.objects._spec import exclude_internal, harden_limits, scale_spec, site
from dexforge.assets.objects.base import BuildRequest, JointInfo, ObjectAsset, ObjectInfo
from dexforge.errors import AssetError

SOURCE = "gymnasium-robotics kitchen_franka (adept_models)"
LICENSE = "Apache-2.0 (Copyright 2020 Google LLC)"
FACE_MINUS_X = "0.7071068 0 0 -0.7071068"  # -90 deg about z: the kitchen's -y front becomes -x


@lru_cache(maxsize=1)
def kitchen_dir() -> Path:
    try:
        import gymnasium_robotics
    except ImportError as exc:  # pragma: no cover - a core dependency
        raise AssetError("kitchen objects need gymnasium-robotics: pip install gymnasium-robotics") from exc
    d = Path(gymnasium_robotics.__file__).parent / "envs" / "assets" / "kitchen_franka" / "kitchen_assets"
    if not (d / "item_assets").is_dir():
        raise AssetError(f"gymnasium-robotics kitchen assets not found under {d}; reinstall gymnasium-robotics")
    return d


def _inner(xml: str) -> str:
    """Contents of a ``<mujocoinclude>`` file without the wrapper, comments, compiler and equality blocks."""
    xml = re.sub(r"<!--.*?-->", "", xml, flags=re.S)
    xml = re.sub(r"</?mujocoinclude>", "", xml)
    xml = re.sub(r"<compiler[^>]*/>", "", xml)
    xml = re.sub(r"<equality>.*?</equality>", "", xml, flags=re.S)
    xml = re.sub(r"<light [^>]*/>", "", xml)
    return xml


def _absolute_files(xml: str) -> str:
    d = kitchen_dir()

    def repl(m: re.Match) -> str:
        name = Path(m.group(1)).name
        sub = "textures" if name.lower().endswith(".png") else "meshes"
        return f'file="{d / sub / name}"'

    return re.sub(r'file="([^"]+)"', repl, xml)


def _read(item: str, part: str) -> str:
    path = kitchen_dir() / "item_assets" / f"{item}_{part}.xml"
    try:
        return _absolute_files(_inner(path.read_text()))
    except OSError as exc:
        raise AssetError(f"cannot read kitchen asset {path}: {exc}") from exc


def _compose(item: str, body_xml: str, quat: str | None) -> mujoco.MjSpec:
    frame = f'<frame name="orient" quat="{quat}">' if quat else '<frame name="orient">'
    xml = (f'<mujoco model="kitchen_{item}"><compiler angle="radian" inertiafromgeom="auto" '
           f'inertiagrouprange="4 4"/>{_read(item, "asset")}<worldbody><body name="root">{frame}{body_xml}'
           f"</frame></body></worldbody></mujoco>")
    try:
        spec = mujoco.MjSpec.from_string(xml)
    except Exception as exc:
        raise AssetError(f"kitchen item '{item}' failed to load from {kitchen_dir()}: {exc}") from exc
    spec.compiler.degree = False
    return spec


def _add_handle(spec: mujoco.MjSpec, parent: str, name: str, from_site: str) -> None:
    """Add an (empty) handle body at an original grasp site, with a ``<name>_site`` site."""
    src = spec.site(from_site)
    if src is None:
        raise AssetError(f"kitchen asset changed: site '{from_site}' not found")
    h = spec.body(parent).add_body(name=name, pos=list(src.pos))
    site(h, f"{name}_site", (0, 0, 0), size=0.008)


def _finish(spec: mujoco.MjSpec, req: BuildRequest) -> mujoco.MjSpec:
    s = check_scale(req)
    recentre(spec)
    exclude_internal(spec)
    harden_limits(spec)
    return scale_spec(spec, s)


# ------------------------------------------------------------------------------------------- builders


def _microwave(req: BuildRequest) -> mujoco.MjSpec:
    spec = _compose("microwave", _read("microwave", "chain"), FACE_MINUS_X)
    _add_handle(spec, "microdoorroot", "microwave_handle", "microhandle_site")
    return _finish(spec, req)


def _hinge_cabinet(req: BuildRequest) -> mujoco.MjSpec:
    spec = _compose("hingecabinet", _read("hingecabinet", "chain"), FACE_MINUS_X)
    _add_handle(spec, "hingeleftdoor", "left_door_handle", "hinge_site1")
    _add_handle(spec, "hingerightdoor", "right_door_handle", "hinge_site2")
    return _finish(spec, req)


def _slide_cabinet(req: BuildRequest) -> mujoco.MjSpec:
    spec = _compose("slidecabinet", _read("slidecabinet", "chain"), FACE_MINUS_X)
    _add_handle(spec, "slidelink", "slide_door_handle", "slide_site")
    return _finish(spec, req)


def _kettle(req: BuildRequest) -> mujoco.MjSpec:
    spec = _compose("kettle", _read("kettle", "chain"), None)
    _add_handle(spec, "kettleroot", "kettle_handle", "kettle_site")
    return _finish(spec, req)


def _knob_body(i: int, x: float) -> str:
    """One original oven knob (geoms, joint, site) on the front control strip (front = -y here)."""
    return f"""
      <body name="knob_{i}" euler="1.57 0 0" pos="{x} -0.655 -0.045">
        <joint name="knob_Joint_{i}" axis="0 0 1" type="hinge" limited="true" range="-1.57 0"/>
        <geom type="box" pos="0 0 .038" size=".014 .048 .018"/>
        <geom type="cylinder" pos="0 0 .013" size=".05 .008"/>
        <geom type="cylinder" pos="0 0.048 .037" size=".014 .018" rgba="1 0 0 1"/>
        <geom class="oven_collision" type="box" pos="0 0 .038" size=".014 .048 .018" mass=".01"/>
        <geom class="oven_collision" type="cylinder" pos="0 0 .013" size=".05 .008" mass=".01"/>
        <site type="sphere" name="knob{i}_site" pos="0 0 .038" size=".01" group="3" rgba="1 1 0 1"/>
      </body>"""


def _oven(req: BuildRequest) -> mujoco.MjSpec:
    # burner plate / rim offsets relative to the oventop mesh, taken from the original oven chain
    burners = [(-0.223, -0.394), (-0.220, 0.047), (0.221, 0.047), (0.223, -0.394)]
    plates = "".join(
        f'<geom material="oven_black" mesh="burnerplate" pos="{x} {y} 0.022"/>'
        f'<geom mesh="stoverim" pos="{x} {y + 0.001} 0.012"/>'
        for x, y in burners
    )
    knobs = "".join(_knob_body(i + 1, x) for i, x in enumerate((0.3, 0.1, -0.1, -0.3)))
    body = f"""
    <body name="ovenroot" childclass="oven">
      <geom material="oven_black" mesh="oventop"/>
      {plates}
      <geom material="oven_black" type="box" pos="0 -0.635 -0.045" size="0.497 0.02 0.06"/>
      <geom class="oven_collision" type="box" pos="0 0 0" size="0.497 0.615 0.028" mass="8"/>
      <geom class="oven_collision" type="box" pos="0 -0.635 -0.045" size="0.497 0.02 0.06" mass="1"/>
      {knobs}
    </body>"""
    spec = _compose("oven", body, FACE_MINUS_X)
    for i in range(1, 5):
        h = spec.body(f"knob_{i}")
        site(h, f"knob_{i}_handle_site", (0, 0, 0.038), size=0.008)
    return _finish(spec, req)


# ------------------------------------------------------------------------------------------- registry

_K = dict(kind="articulated", fixed_base=True, graspable=False, source=SOURCE, license=LICENSE)


def _knob(i: int) -> JointInfo:
    return JointInfo(f"knob_Joint_{i}", "hinge", (-1.57, 0.0), handle=f"knob_{i}", closed=0.0)


_CATALOG: list[tuple[ObjectInfo, object]] = [
    (ObjectInfo(id="kitchen/microwave", category="appliance", size=(0.53, 0.69, 0.38), mass=3.26,
                description="the Franka-kitchen microwave; its door (hinge on the +y side) opens towards -x, pull "
                "the vertical bar handle; objects fit inside",
                joints=(JointInfo("microwave", "hinge", (-2.094, 0.0), handle="microwave_handle", closed=0.0),),
                container=True, tags=("open", "close", "pull", "push", "place"), **_K), _microwave),
    (ObjectInfo(id="kitchen/hinge_cabinet", category="furniture", size=(0.77, 0.8, 0.4), mass=2.58,
                description="the Franka-kitchen wall cabinet with two hinged doors opening towards -x, each "
                "with a vertical bar handle near the middle",
                joints=(JointInfo("left_hinge_cabinet", "hinge", (-1.57, 0.0), handle="left_door_handle"),
                        JointInfo("right_hinge_cabinet", "hinge", (0.0, 1.57), handle="right_door_handle")),
                container=True, tags=("open", "close", "pull", "push", "place"), **_K), _hinge_cabinet),
    (ObjectInfo(id="kitchen/slide_cabinet", category="furniture", size=(0.77, 0.9, 0.4), mass=2.14,
                description="the Franka-kitchen cabinet with a sliding front door; pull the vertical bar handle "
                "sideways towards -y (up to 44 cm) to open it",
                joints=(JointInfo("slide_cabinet", "slide", (0.0, 0.44), handle="slide_door_handle"),),
                container=True, tags=("open", "close", "slide", "push", "pull"), **_K), _slide_cabinet),
    (ObjectInfo(id="kitchen/oven", category="appliance", size=(1.33, 1.0, 0.14), mass=9.08,
                description="the Franka-kitchen stove top with four burners and four rotary burner knobs on its "
                "front (-x) strip; turn a knob (negative angle) to switch a burner on",
                joints=tuple(_knob(i) for i in range(1, 5)), tags=("rotate", "turn_on", "turn_off"),
                **_K), _oven),
    (ObjectInfo(id="kitchen/kettle", category="container", size=(0.32, 0.245, 0.29), mass=0.88, kind="everyday",
                graspable=True, upright=True, container=True, source=SOURCE, license=LICENSE,
                description="the Franka-kitchen kettle; grasp the bar handle on top, spout at -x",
                tags=("grasp", "lift", "place", "push", "pour")), _kettle),
]


def _info_for(info: ObjectInfo):
    return lambda req: scaled_info(info, req)


for _info_, _build in _CATALOG:
    OBJECTS.register(_info_.id, ObjectAsset(info=_info_, build=_build, info_for=_info_for(_info_)))  # type: ignore[arg-type]

KITCHEN_IDS = tuple(i.id for i, _ in _CATALOG)

__all__ = ["KITCHEN_IDS", "kitchen_dir"]
