"""Reading a human instruction for the offline backend: the task it asks for, or a refusal naming the word.

The offline (``heuristic``) backend honours an instruction or refuses it; it never silently turns it into a
different task. :func:`parse_instruction` reads the sentence into a :class:`ParsedInstruction`:

* **verbs** — every clause ("grab the apple and put it in the bowl" has two) must start with a verb of
  :data:`~dexforge.tasks.vocabulary.VERB_FAMILIES` (mapped to task families, :mod:`dexforge.tasks.families`); a verb of
  :data:`REFUSED_VERBS` or an unknown one raises :class:`InstructionRefused` naming it. Clauses must make one
  task: a clause whose family is not part of the main one (:data:`SUBSUMES`) is refused too.
* **objects** — library objects are matched by their names (longest first: "water bottle" before "bottle");
  a noun the library lacks is replaced only by an object of the same kind (:data:`SAME_KIND`: a pear by a
  fruit, a glass by a cup) or a near-identical spelling, and every replacement is noted; any other unknown
  noun ("towel", "shelf") is refused. A named object that cannot play its role (a bottle is too large to spin
  in the palm) is refused, never swapped for another one.

:func:`expand_instruction` turns the parse into a proposal dict; :func:`refusal_dict` is what the responder
answers instead when the parse raised.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass, field

import numpy as np

from dexforge.tasks.errors import TaskGenError
from dexforge.tasks.families import FAMILY_BY_ID, INSTRUCTION_FAMILIES, Family, part_word, words
from dexforge.tasks.vocabulary import (
    COMPLETENESS,
    DEST_PREPS,
    FUNCTION_WORDS,
    LEADING_FILLERS,
    PREP_SKIP,
    REFUSED_VERBS,
    SAME_KIND,
    SOURCE_PREPS,
    SPLIT_PHRASES,
    SUBSUMES,
    VERB_FAMILIES,
)


class InstructionRefused(TaskGenError):
    """The offline backend cannot express an instruction. ``word`` is the verb or noun it could not map,
    ``kind`` is ``verb`` | ``object`` | ``task``, ``reason`` says why."""

    def __init__(self, instruction: str, word: str, kind: str, reason: str, *, actions=(), objects=()):
        self.instruction, self.word, self.kind, self.reason = instruction, word, kind, reason
        self.actions, self.objects = list(actions), list(objects)
        what = {"verb": "the verb", "object": "the object", "task": "the request"}[kind]
        msg = (f"cannot honour the instruction {instruction!r}: {what} '{word}' cannot be mapped by the offline "
               f"heuristic backend ({reason}).")
        if self.actions:
            msg += f"\n  supported actions: {', '.join(self.actions)}"
            msg += f"\n  instruction verbs: {', '.join(task_verbs())}"
        if self.objects:
            msg += f"\n  library objects: {', '.join(self.objects)}"
        msg += ("\n  rephrase with these, or use a real model: --llm openai:<model> | anthropic:<model>")
        super().__init__(msg)

    def to_dict(self) -> dict:
        return {"word": self.word, "kind": self.kind, "reason": self.reason}


def supported_actions() -> list[str]:
    """Atomic action names: the ``dexforge.actions`` registry when it exists, else the proposal schema's."""
    try:
        import dexforge.actions as acts  # noqa: PLC0415 - the registry lives below tasks; read names only

        reg = getattr(acts, "ACTIONS", None)
        names = list(reg.names()) if reg is not None and hasattr(reg, "names") else list(reg or [])
        if names:
            return sorted(names)
    except ImportError:
        pass
    from dexforge.tasks.proposal import ATOMIC_ACTIONS

    return list(ATOMIC_ACTIONS)


def task_verbs() -> list[str]:
    return sorted(VERB_FAMILIES)


# ----------------------------------------------------------------------------------------------- parsing


@dataclass
class Mention:
    """A thing the instruction names: library candidates (same words) or an unknown noun."""

    start: int
    end: int
    word: str
    candidates: list[dict] = field(default_factory=list)
    note: str = ""
    """Set when the word is not a library name and a same-kind object stands in (the substitution)."""
    prep: str = ""
    """The preposition before it ('into the bowl' -> 'into'; '' when none)."""

    @property
    def source(self) -> bool:
        """Named after 'from' / 'off' / 'out of': where the object comes from, not where it goes."""
        return self.prep in SOURCE_PREPS

    @property
    def dest(self) -> bool:
        """Named after a destination preposition ('into the bowl')."""
        return self.prep in DEST_PREPS

    @property
    def on(self) -> bool:
        """'on' / 'onto' / 'on top of': resting on it rather than inside it."""
        return self.prep in ("on", "onto", "upon")


@dataclass
class Clause:
    start: int
    end: int
    verb: str | None
    families: tuple[str, ...] = ()


@dataclass
class ParsedInstruction:
    instruction: str
    clauses: list[Clause]
    mentions: list[Mention]
    parts: list[str]
    """Part words named ('door', 'drawer', 'button') that narrow an unnamed articulated object."""


def _norm(text: str) -> str:
    return " " + re.sub(r"\s+", " ", re.sub(r"[^a-z0-9' ]", " ", text.lower())).strip() + " "


def _forms(o: dict) -> list[str]:
    w = words(o)
    return list(dict.fromkeys([w, w + "s", w + "es", w.replace(" ", ""), w.replace(" ", "") + "s"]))


def _find_phrases(text: str, phrases) -> list[tuple[int, int, str]]:
    """Non-overlapping (start, end, phrase) hits, longest phrase first."""
    hits = []
    for p in sorted(phrases, key=len, reverse=True):
        for m in re.finditer(r"(?<= )" + re.escape(p) + r"(?= )", text):
            hits.append((m.start(), m.end(), p))
    hits.sort(key=lambda h: (-(h[1] - h[0]), h[0]))
    out: list[tuple[int, int, str]] = []
    for h in hits:
        if all(h[1] <= o[0] or h[0] >= o[1] for o in out):
            out.append(h)
    return sorted(out)


def _object_mentions(text: str, objects: list[dict]) -> list[Mention]:
    forms: dict[str, list[dict]] = {}
    for o in objects:
        for f in _forms(o):
            forms.setdefault(f, []).append(o)
    out = []
    for s, e, p in _find_phrases(text, list(forms)):
        out.append(Mention(s, e, p, list(forms[p])))
    return out


def _same_kind(noun: str, objects: list[dict]) -> tuple[list[dict], str]:
    key = noun[:-1] if noun.endswith("s") and noun[:-1] in SAME_KIND else noun
    kind = SAME_KIND.get(key)
    if kind:
        exact = [o for o in objects if words(o).replace(" ", "_") == kind]
        if exact:
            return exact, f"same kind of object: {kind.replace('_', ' ')}"
        cat = [o for o in objects if o.get("category") == kind]
        if cat:
            return cat, f"same category: {kind}"
    names = {words(o): o for o in objects}
    close = [n for n in difflib.get_close_matches(noun, list(names), n=3, cutoff=0.8) if n[0] == noun[0]]
    if close:
        return [names[close[0]]], f"read as a misspelling of '{close[0]}'"
    return [], ""


def _clauses(text: str) -> list[tuple[int, int]]:
    bounds, last = [], 0
    for m in re.finditer(r" (?:and then|then|and|after that|afterwards) | ' |  ", text):
        bounds.append((last, m.start() + 1))
        last = m.end() - 1
    bounds.append((last, len(text)))
    return [(s, e) for s, e in bounds if text[s:e].strip()]


def parse_instruction(instruction: str, objects: list[dict]) -> ParsedInstruction:
    """Verbs, clauses and object mentions of ``instruction``; raises :class:`InstructionRefused`."""
    if not instruction or not instruction.strip():
        raise TaskGenError("the instruction is empty; give a short request such as 'grab the apple'")
    raw = instruction.replace(",", " and ").replace(";", " and ")
    text = _norm(raw)
    for f in LEADING_FILLERS:  # politeness and adverbs carry no task
        text = re.sub(r"(?<= )" + re.escape(f) + r"(?= )", " " * len(f), text)
    refuse = _refuser(instruction, objects)
    mentions = _object_mentions(text, objects)
    verb_hits = [h for h in _find_phrases(text, list(VERB_FAMILIES) + list(REFUSED_VERBS))
                 if all(h[1] <= m.start or h[0] >= m.end for m in mentions)]  # 'spray bottle' is an object
    covered = [(m.start, m.end) for m in mentions] + [(s, e) for s, e, _ in verb_hits]
    clauses: list[Clause] = []
    for cs, ce in _clauses(text):
        vh = [h for h in verb_hits if cs <= h[0] < ce]
        if vh:
            v = vh[0][2]
            rest = text[vh[0][1] - 1:ce] + " "
            v = next((ph for (verb, particle), ph in SPLIT_PHRASES.items()
                      if verb == v and f" {particle} " in rest), v)  # 'turn the bottle upside down'
            if v in REFUSED_VERBS:
                refuse(v, "verb", REFUSED_VERBS[v])
            for _, _, other in vh[1:]:
                if other in REFUSED_VERBS:
                    refuse(other, "verb", REFUSED_VERBS[other])
            clauses.append(Clause(cs, ce, v, VERB_FAMILIES[v]))
            continue
        lead = next((t for t in _tokens(text, cs, ce, []) if t[2] not in ("and", "then", "after", "that")), None)
        if lead is None or lead[2] in FUNCTION_WORDS or any(m.start <= lead[0] < m.end for m in mentions):
            clauses.append(Clause(cs, ce, None))  # 'and the banana': a continuation of the previous clause
            continue
        refuse(lead[2], "verb", "it is not one of the instruction verbs the offline backend maps to actions")
    if not any(c.verb for c in clauses):
        refuse(instruction.strip(), "task", "it names no action")
    # unknown nouns: same-kind substitution or refusal
    for s, e, tok in _tokens(text, 0, len(text), covered):
        if tok in FUNCTION_WORDS or tok.endswith("ly") or tok.isdigit() or len(tok) <= 2:
            continue
        cands, why = _same_kind(tok, objects)
        if not cands:
            refuse(tok, "object", "it is not in the object library and no library object is of the same kind")
        mentions.append(Mention(s, e, tok, cands, note=why))
    mentions.sort(key=lambda m: m.start)
    for m in mentions:
        prev = [w for w in text[:m.start].split() if w not in PREP_SKIP]
        m.prep = prev[-1] if prev and prev[-1] in DEST_PREPS + SOURCE_PREPS + ("upon",) else ""
    parts = [w for w in ("door", "drawer", "lid", "button", "trigger", "knob") if f" {w} " in text]
    return ParsedInstruction(instruction, clauses, mentions, parts)


def _tokens(text: str, start: int, end: int, covered) -> list[tuple[int, int, str]]:
    out = []
    for m in re.finditer(r"[a-z0-9']+", text[start:end]):
        s, e = start + m.start(), start + m.end()
        if any(cs <= s < ce for cs, ce in covered):
            continue
        out.append((s, e, m.group(0).strip("'")))
    return out


def _refuser(instruction: str, objects: list[dict]):
    def refuse(word: str, kind: str, reason: str):
        raise InstructionRefused(instruction, word, kind, reason, actions=supported_actions(),
                                 objects=sorted({words(o) for o in objects}))

    return refuse


# ------------------------------------------------------------------------------------ family and roles


def _family_for(clause: Clause, mentions: list[Mention], text_objs: list[Mention]) -> str | None:
    """The clause's family: the first candidate whose first role the clause's first object can play."""
    inside = [m for m in text_objs if clause.start <= m.start < clause.end and not m.source]
    first = next(iter(inside), None)
    dest = next((m for m in inside if m.dest), None)
    for fid in clause.families:
        if fid == "place":
            if dest is None:
                return "place_in"
            for cand in ("store_in", "place_in", "place_on", "stack"):
                fam = _fam(cand)
                if any(fam.roles[1][1](o) for o in dest.candidates):
                    if cand == "place_in" and dest.on and any(_fam("place_on").roles[1][1](o)
                                                                 for o in dest.candidates):
                        return "place_on"
                    return cand
            return "place_in"
        fam = _fam(fid)
        if first is None or any(fam.roles[0][1](o) for o in first.candidates):
            return fid
    return clause.families[0] if clause.families else None


def _fam(fid: str) -> Family:
    return FAMILY_BY_ID.get(fid) or INSTRUCTION_FAMILIES[fid]


def choose_family(parsed: ParsedInstruction) -> str:
    refuse = _refuser(parsed.instruction, [])
    fams = [(_family_for(c, parsed.mentions, parsed.mentions), c) for c in parsed.clauses if c.verb]
    ids = [f for f, _ in fams if f]
    main = min(ids, key=COMPLETENESS.index)
    if "open" in ids and main in ("place_in", "place_on") and any(
            FAMILY_BY_ID["store_in"].roles[1][1](o) for m in parsed.mentions for o in m.candidates):
        main = "store_in"  # 'open the drawer and put the apple inside' is one store task
    for fid, clause in fams:
        if fid == main or fid in SUBSUMES[main] or (fid in ("place_in", "place_on", "stack") and "place" in
                                                   SUBSUMES[main]):
            continue
        refuse(clause.verb or "", "task", f"it asks for a second task ('{fid}') besides '{main}'; the offline "
               "backend makes one task per instruction — run them one at a time")
    return main


def expand_instruction(instruction: str, objects: list[dict], *, seed: int) -> dict:
    """A proposal dict that does what ``instruction`` asks and no more; substitutions noted in the dict."""
    from dexforge.tasks.generator import build_proposal

    rng = np.random.default_rng(seed)
    parsed = parse_instruction(instruction, objects)
    fid = choose_family(parsed)
    fam = _fam(fid)
    refuse = _refuser(instruction, objects)
    pending = [m for m in parsed.mentions if not m.source]
    notes: list[str] = []
    chosen: list[dict | None] = [None] * len(fam.roles)
    for r, (_role, pred) in enumerate(fam.roles):  # named objects first, destinations for the later roles
        # the acted-on object is never a destination ('stack the book on the block' keeps the book on top)
        dests = [m for m in pending if m.dest]
        order = (dests or pending) if r > 0 else ([m for m in pending if not m.dest] or pending)
        for m in order:
            prev = [c for c in chosen[:r] if c is not None]
            fits = [o for o in m.candidates if pred(o) and o not in prev
                    and (r == 0 or len(prev) < r or fam.compatible(*prev, o))]
            if fits:
                chosen[r] = fits[0]
                pending.remove(m)
                if m.note:
                    notes.append(f"'{m.word}' is not in the object library; using {fits[0]['id']} instead ({m.note})")
                break
    named_left = [m for m in pending if m.candidates]
    for m in named_left:  # a named object no role took: refuse, never drop it or swap it for another
        r = next((k for k, c in enumerate(chosen) if c is None), None)
        if r is None:
            refuse(m.word, "object", f"a '{fam.id}' task uses {len(fam.roles)} object(s); the {m.word} would "
                   "be left out")
        role, pred = fam.roles[r]
        if any(pred(o) for o in m.candidates):
            refuse(m.word, "object", f"the {' and the '.join(words(c) for c in chosen if c)} and the {m.word} do "
                   f"not go together in a '{fam.id}' task (size or kind)")
        fitting = sorted({words(o) for o in objects if pred(o)})
        refuse(m.word, "object", f"the {m.word} cannot be the {role} object of a '{fam.id}' task "
               f"(objects that can: {', '.join(fitting) or 'none'})")
    for r, (role, pred) in enumerate(fam.roles):  # roles the sentence leaves open: filled in, and said so
        if chosen[r] is not None:
            continue
        prev = [c for c in chosen if c is not None]
        pool = [o for o in objects if pred(o) and o not in prev
                and (r == 0 or fam.compatible(*[c for c in chosen[:r] if c], o))]
        if parsed.parts:
            pool = [o for o in pool if any(p in part_word(o) for p in parsed.parts)] or pool
        if not pool:
            refuse(fam.id, "task", f"no library object can play the '{role}' role")
        chosen[r] = pool[int(rng.integers(len(pool)))]
        notes.append(f"the instruction names no {role} object; chose {chosen[r]['id']}")
    context = [m.candidates[0] for m in parsed.mentions if m.source and m.candidates[0] not in chosen]
    prop = build_proposal(fam, tuple(c for c in chosen if c is not None), rng, phrasing=0, context_obj=context[0] if context else None)
    prop["instruction"] = instruction
    prop["interpreted_goal"] = prop["description"]
    prop["substitutions"] = notes
    prop["spatial_considerations"].append("kept to the action the instruction asks for; nothing added")
    return prop


def refusal_dict(exc: InstructionRefused) -> dict:
    """The responder's answer when the instruction is refused (the prompt's ``refusal`` format)."""
    return {"refusal": exc.to_dict()}
