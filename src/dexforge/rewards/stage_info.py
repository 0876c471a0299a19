"""What a stage asks for, in structured form: atomic action, objects, joint and thresholds.

The prompts carry the free text (instruction, success sentence); :func:`describe_stage` derives the facts the
offline responders need (``context`` of the request, never sent to a real model) from the stage, its
success sentence and the scene.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, field
from typing import Any

ACTIONS = ("approach", "grasp", "lift", "move", "place", "release", "open", "close", "push", "rotate", "press")
"""Atomic actions with a reward/success/observation template (``dexforge.rewards.templates``)."""

_WORDS = {
    "approach": ("approach", "reach", "go to", "move to the", "pre-grasp"),
    "grasp": ("grasp", "grab", "grip", "hold", "pick"),
    "lift": ("lift", "raise", "pick up"),
    "move": ("move", "carry", "transport", "bring"),
    "place": ("place", "put", "set down", "drop"),
    "release": ("release", "let go", "open the hand"),
    "open": ("open", "pull"),
    "close": ("close", "shut"),
    "push": ("push", "slide", "shove"),
    "rotate": ("rotate", "turn", "twist", "pour", "tilt"),
    "press": ("press", "push the button", "click", "trigger", "activate", "switch on"),
}
_NUM = r"(\d+(?:\.\d+)?)"


@dataclass
class StageFacts:
    """Structured description of one stage for the offline responders."""

    action: str
    """One of :data:`ACTIONS`."""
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


def classify_action(name: str, instruction: str, method: str = "RL") -> str:
    """The atomic action of a stage from its name (``01_grasp_apple``) or instruction words."""
    for tok in re.split(r"[_\W]+", name.lower()):
        if tok in ACTIONS:
            return tok
        if tok == "pull":
            return "open"
    text = instruction.lower()
    best, pos = None, len(text) + 1
    for act, words in _WORDS.items():
        for w in words:
            i = text.find(w)
            if 0 <= i < pos:
                best, pos = act, i
    if best is not None:
        return best
    return "approach" if method == "motion_planning" else "grasp"


def _find_object(text: str, names: list[str]) -> str | None:
    low = text.lower()
    hits = [(low.find(n.replace("_", " ")), n) for n in names if n.replace("_", " ") in low]
    hits += [(low.find(n), n) for n in names if n in low and (low.find(n), n) not in hits]
    return min(hits)[1] if hits else None


def describe_stage(stage, scene, *, sim=None) -> StageFacts:
    """Facts of ``stage`` (a :class:`~dexforge.scene.config.StageConfig` or dict) in ``scene`` (SceneConfig).

    ``sim`` (a BatchSim of the scene), when given, supplies joint names and ranges.
    """
    st = stage if isinstance(stage, dict) else stage.model_dump(mode="json")
    name, instr, success = str(st.get("name") or ""), str(st.get("instruction") or ""), str(st.get("success") or "")
    method = str(st.get("method") or "RL")
    names = [o.name for o in scene.objects]
    act = classify_action(name, instr, method)
    tgt = st.get("target") or {}
    obj = None
    m = re.match(r"^\d+_[a-z]+_(.+)$", name)
    if m and m.group(1) in names:
        obj = m.group(1)
    obj = obj or _find_object(instr, names) or tgt.get("object") or _find_object(success, names)
    if obj is None and names:
        obj = names[0]
    dest = None
    if act in ("place", "move", "push", "release", "rotate"):
        rest = [n for n in names if n != obj]
        dest = _find_object(success, rest) or _find_object(instr, rest)
        if dest is None and act == "move" and tgt.get("object") not in (None, obj):
            dest = tgt.get("object")
    f = StageFacts(action=act, object=obj, dest=dest, has_target=bool(tgt))
    low = success.lower()
    if (m := re.search(_NUM + r"\s*%", low)) is not None:
        f.open_fraction = float(m.group(1)) / 100.0
    if act == "close":
        f.open_fraction = 0.05 if m is None else f.open_fraction
    dists = [float(x) for x in re.findall(_NUM + r"\s*m\b", low)]
    if act == "lift" and dists:
        f.lift_height = dists[0]
    elif dists:
        f.distance = dists[0]
    if (m := re.search(_NUM + r"\s*deg", low)) is not None:
        f.angle = float(m.group(1)) * 3.141592653589793 / 180.0
    if (m := re.search(r"for\s+" + _NUM + r"\s*s\b", low)) is not None:
        f.hold_s = float(m.group(1))
    words = {"two": 2, "three": 3, "four": 4, "five": 5}
    if (m := re.search(r"(two|three|four|five|\d)\s+(?:finger|fingertip)", low)) is not None:
        f.min_contacts = int(words.get(m.group(1), m.group(1)))
    if obj is not None and sim is not None:
        joints = list(sim.joint_names(obj))
        if joints:
            j = next((jj for jj in joints if jj.lower() in low or jj.lower() in instr.lower()), None)
            if j is None:
                lay = sim.layout.objects[obj]
                j = next((jj for jj, jl in lay.joints.items() if jl.handle_body_id is not None), joints[0])
            f.joint = j
            f.joint_range = [float(v) for v in sim.joint_limits(obj, j)]
    if obj is not None:
        f.object_size = _size(scene, obj)
    if dest is not None:
        f.dest_size = _size(scene, dest)
        if act == "move" and tgt.get("object") == dest and f.dest_size is not None and "pos" not in tgt:
            off = tgt.get("offset") or [0.0, 0.0, 0.0]
            base = {"top": 1.0, "center": 0.5, "origin": 0.0}.get(str(tgt.get("anchor", "center")), 0.5)
            f.target_height = float(base * f.dest_size[2] + float(off[2]))
    return f


def _size(scene, name: str) -> list[float] | None:
    """Extents (m) of object ``name`` from its asset's info and the instance's scale, when known."""
    try:
        from dexforge.assets.objects import OBJECTS

        oc = scene.object(name)
        asset = OBJECTS.get(oc.asset) if oc.asset in OBJECTS else None
        size = asset.info.size if asset is not None else None
        return None if size is None else [float(s) * float(oc.scale) for s in size]
    except Exception:  # noqa: BLE001 - size is optional
        return None
