"""Ask for task proposals (free or instruction-guided) and verify every object against the library."""

from __future__ import annotations

import re

import yaml

from dexforge.tasks.errors import TaskGenError
from dexforge.tasks.library import format_library
from dexforge.tasks.proposal import ATOMIC_ACTIONS, MAX_STEPS, Proposal, verify_proposal

PROPOSE_TEMPERATURE = 1.2
"""GenDexHand samples proposals at temperature 1.2 for diversity."""


def normalize_proposal(d) -> dict:
    """Accept common variants real models write (``selected_objects``, 'grasp apple' action phrases)."""
    if not isinstance(d, dict):
        raise ValueError("the proposal must be a mapping with task_name, description, objects, steps")
    d = dict(d)
    if "objects" not in d and "selected_objects" in d:
        d["objects"] = d.pop("selected_objects")
    objs = []
    for o in d.get("objects") or []:
        if isinstance(o, str):
            o = {"asset": o}
        o = dict(o)
        if "name" not in o and "asset" in o:
            o["name"] = re.sub(r"[^A-Za-z0-9_]", "_", str(o["asset"]).rsplit("/", 1)[-1])
        if "note" not in o and "properties" in o:
            o["note"] = str(o["properties"])
        objs.append(o)
    d["objects"] = objs
    names = [o.get("name") for o in objs]
    steps = []
    for s in d.get("steps") or []:
        s = dict(s)
        act = str(s.get("action", "")).strip().lower()
        if " " in act and "object" not in s:
            verb, rest = act.split(" ", 1)
            s["text"] = s.get("text") or act
            act = verb
            for n in names:
                if n and n.replace("_", " ") in rest or (n and n in rest):
                    s["object"] = n
                    break
        s["action"] = act
        if "control_mode" in s:
            s["control_mode"] = str(s["control_mode"]).strip().lower()
        if "reason" not in s and "explanation" in s:
            s["reason"] = str(s["explanation"])
        steps.append(s)
    d["steps"] = steps
    if isinstance(d.get("success_criteria"), str):
        d["success_criteria"] = [d["success_criteria"]]
    if isinstance(d.get("scene_context"), dict):
        sc = dict(d["scene_context"])
        for k in ("complexity", "duration"):
            if isinstance(sc.get(k), str):
                sc[k] = sc[k].strip().capitalize()
        d["scene_context"] = sc
    return d


def _validator(available: set[str], result: list, refusal: list | None = None):
    def check(value):
        if refusal is not None and isinstance(value, dict) and isinstance(value.get("refusal"), dict):
            r = value["refusal"]
            if not str(r.get("word", "")).strip():
                raise ValueError("refusal.word: name the verb or object you cannot map")
            refusal[:] = [r]
            return
        p = Proposal.model_validate(normalize_proposal(value))
        problems = verify_proposal(p, available)
        bad = [s.action for s in p.steps if s.action not in ATOMIC_ACTIONS]
        if bad:
            problems.append(f"non-atomic actions {bad}; use only {', '.join(ATOMIC_ACTIONS)}")
        if problems:
            raise ValueError("; ".join(problems))
        result[:] = [p]

    return check


def robot_text(robot: dict) -> str:
    return (f"{robot.get('name')} — {robot.get('description', '')}; base at {robot.get('base_pos')}, reach 0.8 m, "
            f"{robot.get('num_fingers', 5)} fingers")


def propose_task(client, *, library: list[dict], robot: dict, seed: int, used: list[dict] | None = None,
                 temperature: float = PROPOSE_TEMPERATURE, max_attempts: int = 3, samples: int = 1,
                 novelty=None) -> Proposal:
    """One free proposal; re-asked (naming the missing ids) until every object exists.

    With ``samples > 1`` several independent proposals are drawn and the one whose description is least
    similar to the batch so far (``novelty.similarity``) is kept.
    """
    from dexforge.fm import FMParseError, ask_yaml

    used = used or []
    avoid = "; ".join(f"{u['task_name']}: {u.get('description', '')}" for u in used[-30:]) or "none"
    names = {u["task_name"] for u in used}
    found: list[tuple[float, int, Proposal]] = []
    last_error = ""
    for k in range(max(1, samples)):
        result: list[Proposal] = []
        try:
            ask_yaml(client, "task_propose",
                     {"object_catalog": format_library(library), "robot": robot_text(robot), "avoid_tasks": avoid,
                      "max_steps": "5"},
                     validate=_validator({o["id"] for o in library}, result), max_attempts=max_attempts,
                     temperature=temperature, sample=k, context={"objects": library, "seed": seed, "used": used})
        except FMParseError as exc:
            last_error = exc.reason
            continue
        p = result[0]
        sim = novelty.similarity(p.description) if novelty is not None else 0.0
        found.append((sim + (1.0 if p.task_name in names else 0.0), k, p))
    if not found:
        raise TaskGenError(f"no valid task proposal after {max_attempts} attempts: {last_error}")
    return min(found, key=lambda t: (t[0], t[1]))[2]


def propose_from_instruction(client, instruction: str, *, library: list[dict], robot: dict, seed: int,
                             max_attempts: int = 3) -> Proposal:
    """A proposal that fulfils ``instruction`` (nearest object substituted and noted when missing)."""
    from dexforge.fm import FMParseError, ask_yaml

    if not instruction.strip():
        raise TaskGenError("--instruction is empty; give a short request such as 'grab the apple'")
    from dexforge.tasks.instruction import InstructionRefused, supported_actions

    result: list[Proposal] = []
    refusal: list[dict] = []
    try:
        ask_yaml(client, "task_propose_instruction",
                 {"instruction": instruction, "object_catalog": format_library(library), "robot": robot_text(robot),
                  "max_steps": str(MAX_STEPS), "actions": ", ".join(supported_actions())},
                 validate=_validator({o["id"] for o in library}, result, refusal), max_attempts=max_attempts,
                 context={"objects": library, "seed": seed, "instruction": instruction})
    except FMParseError as exc:
        raise TaskGenError(f"could not turn the instruction into a valid proposal: {exc.reason}") from None
    if refusal:
        r = refusal[0]
        kind = str(r.get("kind", "verb")) if str(r.get("kind", "verb")) in ("verb", "object", "task") else "task"
        raise InstructionRefused(instruction, str(r["word"]), kind, str(r.get("reason", "no reason given")),
                                 actions=supported_actions(),
                                 objects=sorted({o["id"].rsplit("/", 1)[-1].replace("_", " ") for o in library}))
    p = result[0]
    p.instruction = instruction  # the user's sentence, verbatim (a model may have reworded it)
    return p


def proposal_yaml(p: Proposal) -> str:
    return yaml.safe_dump(p.model_dump(mode="json", exclude={"template"}), sort_keys=False, width=100)
