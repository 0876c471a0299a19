"""The relation grammar the offline responder reads instructions with.

``parse(instruction, objects)`` finds the verb (push/slide -> push mode, otherwise grasp), the objects
mentioned (by name words, colour/side words and category; plurals select every object of the category),
the relation and the reference object, and orientation modifiers:

============== =======================================================================================
relation        meaning (frame: +x forward, +y left)
============== =======================================================================================
on / in         rest on the reference's upward surface (its keypoints' median height), centred on it
left_of         beside it at +y;   right_of: at -y;   next_to: on the side the mover is on already
in_front_of     at -x (towards the robot);   behind: at +x
aligned_with    same x as the reference (fronts in line), y unchanged
at_edge         the mover's far extremity at the reference's (the table's) outermost keypoint along +x
============== =======================================================================================

Modifiers: ``upright`` (the longest axis vertical: a quarter turn about the horizontal axis that is
neither the longest nor the thinnest), ``flipped`` (a half turn about the longest horizontal axis).
Semantics: a left shoe going "next to" the right shoe goes on its left (and vice versa).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from dexforge.errors import ConfigError

RELATIONS: list[tuple[str, str]] = [
    (r"\bto the left of\b|\bleft of\b", "left_of"),
    (r"\bto the right of\b|\bright of\b", "right_of"),
    (r"\bin front of\b", "in_front_of"),
    (r"\bbehind\b|\bin back of\b", "behind"),
    (r"\bnext to\b|\bbeside\b|\bby the\b", "next_to"),
    (r"\baligned with\b|\balign(?:ed)? it with\b|\bin line with\b|\balign with\b", "aligned_with"),
    (r"\b(?:to |at |on )?the edge of\b|\bedge of\b", "at_edge"),
    (r"\bon top of\b|\bonto\b|\bon\b", "on"),
    (r"\binto\b|\binside\b|\bin\b", "in"),
]
"""(regex, relation) in matching priority."""

PUSH_VERBS = ("push", "slide", "nudge", "shove", "sweep")
GRASP_VERBS = ("place", "put", "move", "stand", "set", "flip", "lift", "stow", "pick", "turn", "lay")


@dataclass
class Goal:
    """One stage: move ``mover`` into ``relation`` with ``reference``."""

    mover: str
    relation: str
    reference: str | None
    grasp: bool
    modifiers: tuple[str, ...] = ()
    after: str | None = None
    """For a second object placed on the same reference: the object it goes beside."""

    def describe(self) -> str:
        mod = f" ({', '.join(self.modifiers)})" if self.modifiers else ""
        how = "grasp" if self.grasp else "push"
        beside = f", beside {self.after}" if self.after else ""
        return f"{how} {self.mover} {self.relation.replace('_', ' ')} {self.reference or ''}{beside}{mod}".strip()


@dataclass
class Parsed:
    movers: list[str]
    relation: str
    reference: str | None
    grasp: bool
    modifiers: tuple[str, ...] = ()
    notes: list[str] = field(default_factory=list)


def _words(name: str) -> list[str]:
    return [w for w in re.split(r"[_\s]+", name.lower()) if w]


def _mentions(text: str, objects: dict[str, dict]) -> list[tuple[int, list[str]]]:
    """(position, object names) for every object mention in ``text``, longest phrase first."""
    found: list[tuple[int, int, list[str]]] = []
    for name in objects:
        words = _words(name)
        phrases = {" ".join(words), " ".join(reversed(words)), name.lower()}
        for p in phrases:
            for m in re.finditer(rf"\b{re.escape(p)}s?\b", text):
                found.append((m.start(), m.end(), [name]))
    by_head: dict[str, list[str]] = {}
    for name, meta in objects.items():
        for h in {_words(name)[-1], str(meta.get("category", ""))} - {"", "furniture", "container"}:
            by_head.setdefault(h, []).append(name)
    for head, names in by_head.items():
        for m in re.finditer(rf"\b{re.escape(head)}(s?)\b", text):
            if any(a <= m.start() < b for a, b, _ in found):
                continue
            plural = bool(m.group(1)) or bool(re.search(r"\b(both|all|two)\s+$", text[: m.start()]))
            found.append((m.start(), m.end(), list(names) if plural else list(names[:1])))
    found.sort(key=lambda t: (t[0], -(t[1] - t[0])))
    out, end = [], -1
    for a, b, names in found:
        if a >= end:
            out.append((a, names))
            end = b
    return out


def parse(instruction: str, objects: dict[str, dict]) -> Parsed:
    """Read ``instruction`` against the scene's ``objects`` (name -> metadata with ``category``)."""
    text = " " + instruction.lower().strip().rstrip(".") + " "
    objects = {**objects, "table": objects.get("table", {"category": "table"})}
    grasp = not any(re.search(rf"\b{v}\w*\b", text) for v in PUSH_VERBS)
    mods = []
    if re.search(r"\bupright\b|\bstand\b", text):
        mods.append("upright")
    if re.search(r"\bflip\w*\b|\bupside down\b", text):
        mods.append("flipped")
    rel, rel_at = None, len(text)
    for pat, name in RELATIONS:  # the earliest relation phrase; ties go to the one listed first
        m = re.search(pat, text)
        if m and m.start() < rel_at:
            rel, rel_at = name, m.start()
    mentions = _mentions(text, objects)
    before = [n for p, names in mentions if p < rel_at for n in names]
    after = [n for p, names in mentions if p > rel_at for n in names]
    movers = [n for n in dict.fromkeys(before) if n != "table" and not objects[n].get("static")]
    if not movers:
        raise ConfigError(f"no movable object named before the relation in {instruction!r} "
                          f"(objects: {', '.join(o for o in objects if o != 'table')})", "instruction")
    if rel is None:
        if mods:
            return Parsed(movers, "in_place", None, grasp, tuple(mods))
        raise ConfigError(f"no spatial relation found in {instruction!r} (known: on, in, left of, right of, next to, "
                          "in front of, behind, aligned with, at the edge of, upright, flipped)", "instruction")
    ref = next((n for n in after if n not in movers), None)
    if ref is None:
        raise ConfigError(f"no reference object after '{rel.replace('_', ' ')}' in {instruction!r}", "instruction")
    if rel == "next_to" and len(movers) == 1:
        m_side, r_side = _side(movers[0]), _side(ref)
        if m_side and r_side and m_side != r_side:
            rel = "left_of" if m_side == "left" else "right_of"
    return Parsed(movers, rel, ref, grasp, tuple(mods))


def _side(name: str) -> str | None:
    w = _words(name)
    return "left" if "left" in w else "right" if "right" in w else None


def goals(p: Parsed) -> list[Goal]:
    """The stages of a parsed instruction: one per mover; several movers onto one reference go side by side
    (a left/right pair in that order)."""
    movers = list(p.movers)
    if len(movers) > 1:
        movers.sort(key=lambda n: {"left": 0, None: 1, "right": 2}[_side(n)])
    out, prev = [], None
    for m in movers:
        out.append(Goal(m, p.relation, p.reference, p.grasp, p.modifiers, after=prev if p.relation in ("on", "in") else None))
        prev = m
    return out
