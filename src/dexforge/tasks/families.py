"""Task families for the offline proposal generator: verbs x compatible objects, from affordance metadata.

A family names the object roles it needs (each a predicate over a library entry's prompt dict), the
atomic steps it produces, and several phrasings. :func:`enumerate_candidates` lists every
(family, objects) combination the library supports; the generator then picks novel ones.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

Obj = dict


def _max(o: Obj) -> float:
    return max(o["size_m"])


def _name(o: Obj) -> str:
    return o["id"].rsplit("/", 1)[-1]


def words(o: Obj) -> str:
    """'tennis_ball' -> 'tennis ball'."""
    return _name(o).replace("_", " ")


def small_graspable(o: Obj) -> bool:
    return bool(o.get("graspable")) and not o.get("articulated_joints") and _max(o) <= 0.25 and o["kind"] != "functional"


def open_container(o: Obj) -> bool:
    return bool(o.get("container")) and not o.get("articulated_joints") and o["kind"] != "functional" and \
        min(o["size_m"][:2]) >= 0.075 and _max(o) <= 0.3


def articulated(o: Obj) -> bool:
    return bool(o.get("articulated_joints")) and o["kind"] == "articulated" and _max(o) <= 0.6


def articulated_container(o: Obj) -> bool:
    return articulated(o) and bool(o.get("container"))


def functional(o: Obj) -> bool:
    return o["kind"] == "functional" and bool(o.get("activation_joint"))


def rotatable(o: Obj) -> bool:
    return small_graspable(o) and ("rotate" in o.get("affordances", ()) or "roll" in o.get("affordances", ())) \
        and _max(o) <= 0.18


def pourable(o: Obj) -> bool:
    return small_graspable(o) and "pour" in o.get("affordances", ()) and bool(o.get("upright"))


def stackable(o: Obj) -> bool:
    return small_graspable(o) and "stack" in o.get("affordances", ()) and not o.get("container") and _max(o) <= 0.12


def flat_support(o: Obj) -> bool:
    return o["id"].endswith(("/plate", "/book")) or (o.get("container") and o["size_m"][2] <= 0.03)


def support_surface(o: Obj) -> bool:
    """Something to set an object on: a flat support, or furniture whose affordances say 'place_on'."""
    return bool(flat_support(o)) or ("place_on" in o.get("affordances", ()) and not o.get("graspable"))


def pushable(o: Obj) -> bool:
    return small_graspable(o) and "push" in o.get("affordances", ()) and "roll" not in o.get("affordances", ()) \
        and not o.get("upright") and _max(o) >= 0.05


def fits_in(item: Obj, box: Obj) -> bool:
    return _max(item) <= 0.85 * min(box["size_m"][:2]) or flat_support(box)


@dataclass(frozen=True)
class Family:
    """A kind of task: roles (predicates), compatibility test, steps and phrasings."""

    id: str
    roles: tuple[tuple[str, Callable[[Obj], bool]], ...]
    """(role name, predicate); role names become the scene object roles."""
    category: str
    phrasings: tuple[str, ...]
    """Description templates; ``{a}``, ``{b}`` are the objects' words, ``{part}`` the articulated part."""
    compatible: Callable[..., bool] = lambda *objs: True


FAMILIES: tuple[Family, ...] = (
    Family("lift", (("manipulated", small_graspable),), "Pick-and-Place",
           ("Pick up the {a} from the table and hold it in the air.",
            "Grab the {a} and raise it a hand's width above the table.",
            "Lift the {a} off the tabletop without dropping it.",
            "Hoist the {a} upward and keep a steady grip on it.",
            "Take hold of the {a} and carry it clear of the surface.")),
    Family("place_in", (("manipulated", small_graspable), ("container", open_container)), "Pick-and-Place",
           ("Put the {a} into the {b}.", "Drop the {a} inside the {b} standing nearby.",
            "Transfer the {a} from the table into the {b}.",
            "Fill the {b} by placing the {a} in it.",
            "Deposit the {a} in the {b} and let go."),
           lambda a, b: fits_in(a, b) and a["id"] != b["id"]),
    Family("stack", (("manipulated", stackable), ("support", flat_support)), "Stacking",
           ("Stack the {a} on top of the {b}.", "Set the {a} down so it rests on the {b}.",
            "Balance the {a} on the {b}.", "Build a small tower: the {a} goes on the {b}.",
            "Perch the {a} upon the {b} without knocking it over."),
           lambda a, b: a["id"] != b["id"]),
    Family("open", (("articulated", articulated),), "Articulated",
           ("Open the {part} of the {a}.", "Pull the {a}'s {part} open by its handle.",
            "Swing the {part} of the {a} wide open.", "Unlatch the {a} and reveal its interior.",
            "Hook the handle and draw the {a} {part} outward.")),
    Family("close", (("articulated", articulated),), "Articulated",
           ("Close the {a}'s open {part}.", "Shut the {part} of the {a}, which starts open.",
            "Push the open {part} of the {a} back until it is closed.",
            "Seal the {a} by returning its {part} to the shut position.",
            "The {a} was left open; press its {part} closed.")),
    Family("store_in", (("manipulated", small_graspable), ("articulated", articulated_container)),
           "Container-Manipulation",
           ("Open the {b} and put the {a} inside it.", "Stow the {a} in the {b} after opening its {part}.",
            "Open the {part} of the {b}, then place the {a} in it.",
            "Tidy up: store the {a} away in the {b}.",
            "Get the {b} open and tuck the {a} into it."),
           lambda a, b: _max(a) <= 0.15),
    Family("press", (("manipulated", functional),), "Tool-Use",
           ("Pick up the {a} and press its {part} to switch it on.", "Hold the {a} and actuate its {part}.",
            "Activate the {a} by pressing the {part} with a finger.",
            "Operate the {a}: grip it and trigger the {part}.",
            "Use the {a} as a tool by engaging its {part}.")),
    Family("rotate", (("manipulated", rotatable),), "In-Hand-Manipulation",
           ("Rotate the {a} in the palm by a quarter turn.", "Spin the {a} inside the hand while holding it.",
            "Reorient the {a} in hand by turning it ninety degrees.",
            "Twirl the {a} with the fingertips, wrist kept still.",
            "Flip the orientation of the held {a} using finger gaiting.")),
    Family("pour", (("manipulated", pourable), ("container", open_container)), "Tool-Use",
           ("Tilt the {a} over the {b} as if pouring into it.", "Pour from the {a} into the {b}.",
            "Hold the {a} above the {b} and tip it to pour.",
            "Empty the {a}'s contents into the {b}.",
            "Decant from the {a}, aiming at the {b}."),
           lambda a, b: a["id"] != b["id"] and not b["id"].endswith("/plate")),
    Family("push", (("manipulated", pushable), ("support", open_container)), "Non-Prehensile",
           ("Slide the {a} across the table toward the {b}.", "Nudge the {a} along the surface until it reaches the {b}.",
            "Push the {a} over to the {b} without lifting it.",
            "Shove the {a} so that it ends up beside the {b}.",
            "Scoot the {a} next to the {b} by sweeping it."),
           lambda a, b: a["id"] != b["id"]),
)

FAMILY_BY_ID = {f.id: f for f in FAMILIES}

INSTRUCTION_FAMILIES: dict[str, Family] = {
    f.id: f for f in (
        Family("place_on", (("manipulated", small_graspable), ("support", support_surface)), "Pick-and-Place",
               ("Put the {a} on the {b}.",), lambda a, b: a["id"] != b["id"]),
        Family("flip", (("manipulated", small_graspable),), "In-Hand-Manipulation",
               ("Pick up the {a} and turn it upside down.",)),
    )
}
"""Families only an instruction asks for (free proposals keep to :data:`FAMILIES`): resting an object on a
flat support that is not a stacking block, and turning a held object upside down."""


def part_word(o: Obj) -> str:
    """'door', 'drawer', 'lid', 'button', 'trigger'... from the first joint/handle name."""
    if o.get("activation_joint"):
        return o["activation_joint"].replace("_", " ")
    joints = o.get("articulated_joints") or []
    if not joints:
        return "part"
    n = joints[0]["name"]
    for w in ("door", "drawer", "lid", "knob", "slide"):
        if w in n or w in (joints[0].get("handle") or ""):
            w = "drawer" if w == "slide" else w
            return "sliding front" if w == _name(o) else w
    return n.split("_")[0]


def enumerate_candidates(objects: list[Obj]) -> list[tuple[Family, tuple[Obj, ...]]]:
    """Every (family, role objects) combination the library supports."""
    out = []
    for fam in FAMILIES:
        pools = [[o for o in objects if pred(o)] for _, pred in fam.roles]
        for combo in itertools.product(*pools):
            if len({o["id"] for o in combo}) != len(combo):
                continue
            if fam.compatible(*combo):
                out.append((fam, combo))
    return out


ENVIRONMENTS = {
    "fruit": "kitchen", "food": "kitchen", "container": "kitchen", "appliance": "kitchen",
    "stationery": "office", "electronics": "office", "tool": "workshop", "toy": "playroom",
    "household": "living room", "furniture": "living room",
}


def environment_for(objs: tuple[Obj, ...]) -> str:
    votes: dict[str, int] = {}
    for o in objs:
        env = ENVIRONMENTS.get(o["category"], "kitchen")
        votes[env] = votes.get(env, 0) + 1
    return max(sorted(votes), key=lambda k: votes[k])
