"""What a stage asks for, in structured form: atomic action, objects, joint and thresholds.

The prompts carry the free text (instruction, success sentence); :func:`dexforge.actions.facts.describe_stage`
derives these facts (``context`` of the request, never sent to a real model) from the stage, its success
sentence and the scene, reading the action registry. This module holds only the data type and two
action-independent look-ups, so that ``rewards`` (codegen prompts) need not import ``actions``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass
class StageFacts:
    """Structured description of one stage for the offline responders."""

    action: str
    """A registered action name (:data:`dexforge.actions.ACTIONS`)."""
    object: str | None = None
    """Object the stage acts on."""
    dest: str | None = None
    """Destination object (place/move/push), if any."""
    joint: str | None = None
    """Articulated/activation joint involved (open/close/press)."""
    joint_range: list[float] | None = None
    """[low, high] of that joint."""
    open_fraction: float = 0.6
    """open: fraction of the joint range to reach; close: fraction to stay under."""
    lift_height: float = 0.10
    """lift: metres above the start height."""
    distance: float = 0.04
    """Tolerance for approach / move / place / push (m)."""
    angle: float = 1.5708
    """rotate: radians to turn."""
    min_contacts: int = 3
    """grasp: finger groups in contact."""
    hold_s: float = 0.0
    """grasp: seconds the grip must hold without the object slipping ("does not slip for 0.5 s")."""
    object_size: list[float] | None = None
    """Extents of the object (m) when known."""
    dest_size: list[float] | None = None
    """Extents of the destination object (m) when known (its height is the rim the object must clear)."""
    target_height: float | None = None
    """move: height (m) of the carry point above the destination's origin (the stage target's anchor on the
    destination plus its ``offset`` z), when the target is the destination; None: unknown."""
    has_target: bool = False
    """The stage has a target palm pose (approach/move)."""
    actions: list[dict[str, Any]] = field(default_factory=list)
    """For a whole-task stage (no_subgoal mode): the facts of every sub-stage, in order."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def find_object(text: str, names: list[str]) -> str | None:
    """The scene object named earliest in ``text`` (underscores read as spaces), or None."""
    low = text.lower()
    hits = [(low.find(n.replace("_", " ")), n) for n in names if n.replace("_", " ") in low]
    hits += [(low.find(n), n) for n in names if n in low and (low.find(n), n) not in hits]
    return min(hits)[1] if hits else None


def object_size(scene, name: str) -> list[float] | None:
    """Extents (m) of object ``name`` from its asset's info and the instance's scale, when known."""
    try:
        from dexforge.assets.objects import OBJECTS

        oc = scene.object(name)
        asset = OBJECTS.get(oc.asset) if oc.asset in OBJECTS else None
        size = asset.info.size if asset is not None else None
        return None if size is None else [float(s) * float(oc.scale) for s in size]
    except Exception:  # noqa: BLE001 - size is optional
        return None
