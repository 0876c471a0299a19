"""The object contract: semantic metadata (shown to models as "available objects") and a builder.

A builder returns a standalone ``mujoco.MjSpec`` with exactly one root body (child of worldbody), named
``root``, whose frame is the object's origin: for resting objects the origin sits at the centre of the
bottom face, so ``pos.z = table height`` places it on the table. Free objects have no joint in the
returned spec (the scene builder adds a free joint unless ``fixed``); articulated and functional objects
carry their internal joints, named as in :attr:`ObjectInfo.joints`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import mujoco

ObjectKind = Literal["primitive", "everyday", "mesh", "articulated", "functional"]


@dataclass(frozen=True)
class JointInfo:
    """An internal joint of an articulated or functional object."""

    name: str
    type: Literal["hinge", "slide"]
    range: tuple[float, float]
    """Limits in rad (hinge) or m (slide)."""
    handle: str | None = None
    """Body name of the handle link the hand should grasp to move this joint."""
    closed: float = 0.0
    """Joint value meaning 'closed'."""


@dataclass(frozen=True)
class Activation:
    """How a functional object's 'activated' signal is read from simulation state."""

    joint: str
    """Internal joint (trigger, button, twist collar) that is actuated."""
    threshold: float
    """Activated when |q - rest| >= threshold (joint units)."""
    rest: float = 0.0


@dataclass(frozen=True)
class ObjectInfo:
    """Semantic metadata of a library object."""

    id: str
    """Registry id ``<kind-or-set>/<name>``, e.g. ``everyday/apple``, ``primitive/box``."""
    kind: ObjectKind
    category: str
    """Coarse semantic category (fruit, container, tool, furniture, appliance, toy, ...)."""
    size: tuple[float, float, float]
    """Real-world bounding-box extents (x, y, z) in metres at scale 1."""
    mass: float
    """kg at scale 1."""
    graspable: bool
    container: bool = False
    description: str = ""
    joints: tuple[JointInfo, ...] = ()
    sites: dict[str, str] = field(default_factory=dict)
    """Functional sites: ``activation``, ``actuation_dir``, ``effector``, ``functional_axis`` -> site names."""
    activation: Activation | None = None
    upright: bool = False
    """True when the object must stand upright (bottles, containers)."""
    fixed_base: bool = False
    """True for furniture/appliances that never get a free joint."""
    tags: tuple[str, ...] = ()
    """Affordance verbs the object supports (grasp, lift, open, press, pour, ...)."""
    source: str = "procedural (dexforge)"
    license: str = "Apache-2.0"

    def as_prompt_dict(self) -> dict:
        """The compact dict shown to language models."""
        d = {
            "id": self.id,
            "kind": self.kind,
            "category": self.category,
            "size_m": [round(s, 3) for s in self.size],
            "mass_kg": round(self.mass, 3),
            "graspable": self.graspable,
            "container": self.container,
        }
        if self.joints:
            d["articulated_joints"] = [
                {"name": j.name, "type": j.type, "range": list(j.range), "handle": j.handle} for j in self.joints
            ]
        if self.sites:
            d["functional_sites"] = dict(self.sites)
        if self.tags:
            d["affordances"] = list(self.tags)
        if self.description:
            d["description"] = self.description
        return d


@dataclass(frozen=True)
class BuildRequest:
    """Parameters a builder receives from a scene entry."""

    scale: float = 1.0
    size: tuple[float, ...] | None = None
    """Primitive dimensions (box: full extents x,y,z; sphere: (radius,); cylinder/capsule: (radius, height))."""
    mesh: str | None = None
    """Absolute mesh path (``mesh`` kind only)."""
    rgba: tuple[float, float, float, float] | None = None


@dataclass(frozen=True)
class ObjectAsset:
    info: ObjectInfo
    build: Callable[[BuildRequest], mujoco.MjSpec]
    info_for: Callable[[BuildRequest], ObjectInfo] | None = None
    """For parametric assets (primitives, meshes): metadata at the requested size/scale."""

    def resolved_info(self, req: BuildRequest) -> ObjectInfo:
        return self.info_for(req) if self.info_for else self.info
