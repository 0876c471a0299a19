"""Functional tools with one spring-return internal DoF ``functional/<name>`` (CoDex-style objects).

Each object rests un-activated (joint at ``Activation.rest``, held by a joint spring) and carries four sites:

* ``activation`` - where a fingertip presses (on the moving part);
* ``actuation_dir`` - at the same point; its **+z axis** is the press direction;
* ``effector`` - the nozzle / light / outlet point;
* ``functional_axis`` - at the effector; its **+z axis** is the functional direction (spray, beam, outlet).

"Activated" means ``|q - rest| >= threshold`` for the activation joint (:func:`is_activated`). Every object
activates under an 8 N push at ``activation`` along ``actuation_dir`` and springs back when released.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from dexforge.assets.objects._procedural import register_procedural
from dexforge.assets.objects._spec import G, geom, material, quat_z_to, site
from dexforge.assets.objects.base import Activation, JointInfo, ObjectInfo
from dexforge.errors import AssetError

J = mujoco.mjtJoint
SITES = {"activation": "activation", "actuation_dir": "actuation_dir", "effector": "effector",
         "functional_axis": "functional_axis"}
PRESS_FORCE = 8.0
"""Newtons along ``actuation_dir`` that drive every functional object past its threshold."""


def activated(q: float, act: Activation) -> bool:
    """Pure form of the activation test on a joint value."""
    return abs(float(q) - act.rest) >= act.threshold


def activation_level(q: float, act: Activation) -> float:
    """|q - rest| / threshold: 0 at rest, >= 1 when activated."""
    return abs(float(q) - act.rest) / act.threshold


def is_activated(model: mujoco.MjModel, data: mujoco.MjData, prefix: str, info: ObjectInfo) -> bool:
    """Whether the functional object attached under ``prefix`` (e.g. ``"sprayer/"``) is activated now."""
    if info.activation is None:
        raise AssetError(f"object '{info.id}' has no activation joint (not a functional object)")
    name = f"{prefix}{info.activation.joint}"
    try:
        jid = model.joint(name).id
    except KeyError:
        raise AssetError(f"joint '{name}' not in the model; is '{prefix}' the object's instance prefix?") from None
    return activated(data.qpos[model.jnt_qposadr[jid]], info.activation)


def _spring_joint(body, name, jtype, axis, rng, *, stiffness, damping, armature, springref=0.0):
    j = body.add_joint(name=name, type=jtype, axis=list(axis), range=list(rng))
    j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    j.stiffness = [stiffness, 0.0, 0.0]
    j.springref = springref
    j.damping = [damping, 0.0, 0.0]
    j.armature = armature
    return j


def _press_sites(body, pos, direction):
    site(body, "activation", pos, size=0.004, rgba=(0.1, 0.9, 0.1, 0.9))
    site(body, "actuation_dir", pos, quat=quat_z_to(direction), size=0.003, rgba=(0.1, 0.1, 0.9, 0.9))


def _effector_sites(body, pos, direction):
    site(body, "effector", pos, size=0.004, rgba=(0.9, 0.1, 0.1, 0.9))
    site(body, "functional_axis", pos, quat=quat_z_to(direction), size=0.003, rgba=(0.9, 0.5, 0.1, 0.9))


# --------------------------------------------------------------------------------------------- objects


def _draw_spray_bottle(spec, root, rgba):
    bottle = material(spec, "bottle", rgba)
    head = material(spec, "head", (0.95, 0.95, 0.95, 1))
    geom(root, G.mjGEOM_CYLINDER, (0.035, 0.08), (0, 0, 0.08), mat=bottle)
    geom(root, G.mjGEOM_CYLINDER, (0.014, 0.01), (0, 0, 0.17), mat=head)
    geom(root, G.mjGEOM_BOX, (0.035, 0.015, 0.0175), (0.015, 0, 0.1975), mat=head)
    geom(root, G.mjGEOM_CYLINDER, (0.006, 0.006), (0.056, 0, 0.205), quat=quat_z_to((1, 0, 0)), mat=head)
    trig = root.add_body(name="trigger_link", pos=[0.036, 0, 0.18])
    _spring_joint(trig, "trigger", J.mjJNT_HINGE, (0, 1, 0), (0.0, 0.35), stiffness=0.6, damping=0.01,
                  armature=0.0005)
    geom(trig, G.mjGEOM_BOX, (0.005, 0.009, 0.024), (0.008, 0, -0.026), mat=head, density=800.0)
    _press_sites(trig, (0.013, 0, -0.036), (-1, 0, 0))
    _effector_sites(root, (0.062, 0, 0.205), (1, 0, 0))


def _draw_glue_gun(spec, root, rgba):
    body = material(spec, "shell", rgba)
    dark = material(spec, "dark", (0.15, 0.15, 0.15, 1))
    geom(root, G.mjGEOM_BOX, (0.065, 0.018, 0.02), (-0.005, 0, 0.12), mat=body)  # barrel
    tilt = 0.26
    geom(root, G.mjGEOM_BOX, (0.016, 0.015, 0.052), (-0.05, 0, 0.052), quat=[math.cos(tilt / 2), 0,
         math.sin(-tilt / 2), 0], mat=body)  # grip, raked back
    geom(root, G.mjGEOM_BOX, (0.004, 0.022, 0.05), (0.045, 0, 0.05), mat=dark)  # fold-out stand
    geom(root, G.mjGEOM_CYLINDER, (0.005, 0.0125), (0.0725, 0, 0.115), quat=quat_z_to((1, 0, 0)), mat=dark)
    geom(root, G.mjGEOM_CYLINDER, (0.0055, 0.02), (-0.09, 0, 0.125), quat=quat_z_to((1, 0, 0)), role="visual",
         rgba=(0.95, 0.95, 0.9, 0.8))  # glue stick
    trig = root.add_body(name="trigger_link", pos=[-0.012, 0, 0.08])
    _spring_joint(trig, "trigger", J.mjJNT_SLIDE, (-1, 0, 0), (0.0, 0.012), stiffness=250.0, damping=2.0,
                  armature=0.2)
    geom(trig, G.mjGEOM_BOX, (0.006, 0.008, 0.018), (0.0, 0, 0.0), mat=dark, density=900.0)
    _press_sites(trig, (0.006, 0, -0.005), (-1, 0, 0))
    _effector_sites(root, (0.085, 0, 0.115), (1, 0, 0))


FLASHLIGHT_BUTTON_DIR = (0.0, 1.0, 0.0)
"""Press direction of the standing flashlight's side button (horizontal, into the tube): the button sits on
the tube's -y side, 11 cm up. Tilting the lens (+z at rest) about y to aim the beam keeps the press
horizontal; on the -x side (facing the robot) the thumb grasps that pressed it ended under the tilted tube,
where the arm could not follow (measured: palm 19-23 cm from its goal)."""


def _draw_flashlight(spec, root, rgba):
    # standing on its flat tail cap (many flashlights tail-stand): tube axis +z, lens on top, an 18 mm side
    # button 3 mm proud of the 38 mm tube
    r, h = 0.019, 0.165
    geom(root, G.mjGEOM_CYLINDER, (r, h / 2), (0, 0, h / 2), mat=material(spec, "tube", rgba))
    geom(root, G.mjGEOM_CYLINDER, (r * 1.001, 0.018), (0, 0, h - 0.018), role="visual",
         rgba=(0.75, 0.75, 0.78, 1))  # bezel
    geom(root, G.mjGEOM_CYLINDER, (r * 0.85, 0.0008), (0, 0, h + 0.0005), role="visual",
         rgba=(1.0, 1.0, 0.8, 0.95))  # lens
    d = np.asarray(FLASHLIGHT_BUTTON_DIR)
    btn = root.add_body(name="button", pos=(-r * d + np.array([0, 0, 0.11])).tolist())
    _spring_joint(btn, "button", J.mjJNT_SLIDE, tuple(d), (0.0, 0.003), stiffness=800.0, damping=5.0,
                  armature=0.2)
    geom(btn, G.mjGEOM_CYLINDER, (0.009, 0.002), (-0.001 * d).tolist(), quat=quat_z_to(d),
         rgba=(0.1, 0.1, 0.1, 1), density=1100.0)
    _press_sites(btn, (-0.003 * d).tolist(), tuple(d))
    _effector_sites(root, (0, 0, h + 0.001), (0, 0, 1))


def _draw_air_duster(spec, root, rgba):
    can = material(spec, "can", rgba)
    geom(root, G.mjGEOM_CYLINDER, (0.033, 0.095), (0, 0, 0.095), mat=can)
    geom(root, G.mjGEOM_CYLINDER, (0.02, 0.004), (0, 0, 0.194), rgba=(0.2, 0.2, 0.2, 1))
    geom(root, G.mjGEOM_CYLINDER, (0.0015, 0.04), (0.052, 0, 0.203), quat=quat_z_to((1, 0, 0)), role="visual",
         rgba=(0.85, 0.1, 0.1, 1))  # straw
    btn = root.add_body(name="actuator", pos=[0, 0, 0.203])
    _spring_joint(btn, "button", J.mjJNT_SLIDE, (0, 0, -1), (0.0, 0.004), stiffness=800.0, damping=5.0,
                  armature=0.2)
    geom(btn, G.mjGEOM_BOX, (0.014, 0.011, 0.005), (0, 0, 0), rgba=(0.15, 0.15, 0.15, 1), density=1000.0)
    _press_sites(btn, (-0.004, 0, 0.005), (0, 0, -1))
    _effector_sites(root, (0.092, 0, 0.203), (1, 0, 0))


def _draw_salt_grinder(spec, root, rgba):
    geom(root, G.mjGEOM_CYLINDER, (0.028, 0.065), (0, 0, 0.065),
         mat=material(spec, "glass", (0.85, 0.88, 0.9, 0.5), specular=0.8, shininess=0.9))
    geom(root, G.mjGEOM_CYLINDER, (0.024, 0.055), (0, 0, 0.065), role="visual", rgba=(0.97, 0.97, 0.97, 1))
    collar = root.add_body(name="collar", pos=[0, 0, 0.13])
    _spring_joint(collar, "twist", J.mjJNT_HINGE, (0, 0, 1), (0.0, 1.2), stiffness=0.15, damping=0.01,
                  armature=0.003)
    cm = material(spec, "collar", rgba, specular=0.7, shininess=0.7)
    geom(collar, G.mjGEOM_CYLINDER, (0.03, 0.0225), (0, 0, 0.0225), mat=cm, density=1200.0)
    for k in range(8):  # grip ribs
        th = 2 * np.pi * k / 8
        geom(collar, G.mjGEOM_BOX, (0.0015, 0.003, 0.02), (0.0302 * math.cos(th), 0.0302 * math.sin(th), 0.0225),
             quat=[math.cos(th / 2), 0, 0, math.sin(th / 2)], role="visual", mat=cm)
    _press_sites(collar, (0.03, 0, 0.0225), (0, 1, 0))
    _effector_sites(root, (0, 0, 0.0), (0, 0, -1))


def _info(name, category, size, mass, description, joint, act, tags, upright=False):
    return ObjectInfo(id=f"functional/{name}", kind="functional", category=category, size=size, mass=mass,
                      graspable=True, description=description, joints=(joint,), sites=dict(SITES),
                      activation=act, upright=upright, tags=tags)


_CATALOG = [
    (_info("spray_bottle", "tool", (0.1, 0.07, 0.215), 0.45,
           "a trigger spray bottle; nozzle points +x; pull the trigger (under the nozzle) towards the bottle "
           "with the index finger to spray",
           JointInfo("trigger", "hinge", (0.0, 0.35), handle="trigger_link", closed=0.0),
           Activation("trigger", 0.2, 0.0), ("grasp", "lift", "place", "spray", "actuate", "press"), True),
     _draw_spray_bottle, (0.3, 0.6, 0.9, 0.7)),
    (_info("hot_glue_gun", "tool", (0.17, 0.044, 0.14), 0.3,
           "a hot glue gun standing on its grip and stand; nozzle points +x; pull the trigger in front of the "
           "grip back (-x) to dispense glue",
           JointInfo("trigger", "slide", (0.0, 0.012), handle="trigger_link", closed=0.0),
           Activation("trigger", 0.007, 0.0), ("grasp", "lift", "place", "actuate", "press")),
     _draw_glue_gun, (0.2, 0.35, 0.75, 1)),
    (_info("flashlight", "tool", (0.038, 0.041, 0.166), 0.15,
           "a flashlight standing on its tail cap, lens on top (+z); press the button on the side of the tube "
           "near the top (it faces -y) to switch it on",
           JointInfo("button", "slide", (0.0, 0.003), handle="button", closed=0.0),
           Activation("button", 0.002, 0.0), ("grasp", "lift", "place", "press", "actuate", "point"), True),
     _draw_flashlight, (0.12, 0.12, 0.14, 1)),
    (_info("air_duster", "tool", (0.125, 0.066, 0.208), 0.3,
           "a can of compressed air standing upright; press the button on top to blow air out of the red straw "
           "(+x)", JointInfo("button", "slide", (0.0, 0.004), handle="actuator", closed=0.0),
           Activation("button", 0.0025, 0.0), ("grasp", "lift", "place", "press", "actuate"), True),
     _draw_air_duster, (0.2, 0.45, 0.8, 1)),
    (_info("salt_grinder", "tool", (0.061, 0.061, 0.175), 0.3,
           "a salt grinder standing upright; twist the top collar about the vertical axis (counter-clockwise "
           "seen from above) to grind salt out of the bottom",
           JointInfo("twist", "hinge", (0.0, 1.2), handle="collar", closed=0.0),
           Activation("twist", 0.5, 0.0), ("grasp", "lift", "place", "rotate", "actuate"), True),
     _draw_salt_grinder, (0.25, 0.25, 0.27, 1)),
]

for _i, _d, _c in _CATALOG:
    register_procedural(_i, _d, _c)

FUNCTIONAL_IDS = tuple(i.id for i, _, _ in _CATALOG)

__all__ = ["FUNCTIONAL_IDS", "PRESS_FORCE", "activated", "activation_level", "is_activated"]
