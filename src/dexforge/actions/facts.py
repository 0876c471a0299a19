"""A stage sentence -> structured :class:`~dexforge.rewards.stage_info.StageFacts`, reading the registry.

:func:`classify_action` names the atomic action (stage-name token first, then the earliest instruction word
any registered action claims); :func:`describe_stage` finds the objects, parses the numbers of the success
sentence once and hands them to the action's :meth:`~dexforge.actions.base.Action.parse`.
"""

from __future__ import annotations

import math
import re

from dexforge.rewards.stage_info import StageFacts, find_object, object_size

_NUM = r"(\d+(?:\.\d+)?)"
_COUNT = {"two": 2, "three": 3, "four": 4, "five": 5}


def classify_action(name: str, instruction: str, method: str = "RL", *, strict: bool = False) -> str:
    """The atomic action of a stage from its name (``01_grasp_apple``) or instruction words.

    Nothing matching: ``strict`` raises a :class:`~dexforge.errors.ConfigError` naming the sentence and the
    registered actions (a stage is never silently turned into another action); otherwise ``approach`` for a
    motion-planning stage, ``grasp`` for an RL one."""
    from dexforge.actions import ACTIONS

    for tok in re.split(r"[_\W]+", name.lower()):
        if tok in ACTIONS:
            return tok
    text = instruction.lower()
    best, pos, length = None, len(text) + 1, 0
    for act, spec in ACTIONS.items():
        hits = [(text.find(w), len(w)) for w in spec.words]
        hits += [(m.start(), len(m.group())) for rx in spec.patterns if (m := re.search(rx, text))]
        for i, n in hits:
            # earliest word wins; at the same position the longer phrase ("push the button" over "push")
            if i >= 0 and (i < pos or (i == pos and n > length)):
                best, pos, length = act, i, n
    if best is not None:
        return best
    if strict:
        from dexforge.errors import ConfigError

        raise ConfigError(f"no registered action matches stage '{name}' ('{instruction}'); actions: "
                          f"{', '.join(ACTIONS.names())} (add a module under dexforge/actions/ or rephrase the "
                          "stage)", "stages.instruction")
    return "approach" if method == "motion_planning" else "grasp"


def parse_numbers(success: str) -> dict:
    """Numbers of a lower-cased success sentence: ``percent`` (fraction), ``metres`` (list), ``degrees``
    (radians), ``hold_s`` (seconds), ``fingers`` (count); None / [] where absent."""
    out: dict = {"percent": None, "metres": [], "degrees": None, "hold_s": None, "fingers": None}
    if (m := re.search(_NUM + r"\s*%", success)) is not None:
        out["percent"] = float(m.group(1)) / 100.0
    out["metres"] = [float(x) for x in re.findall(_NUM + r"\s*m\b", success)]
    if (m := re.search(_NUM + r"\s*deg", success)) is not None:
        out["degrees"] = math.radians(float(m.group(1)))
    if (m := re.search(r"for\s+" + _NUM + r"\s*s\b", success)) is not None:
        out["hold_s"] = float(m.group(1))
    if (m := re.search(r"(two|three|four|five|\d)\s+(?:finger|fingertip)", success)) is not None:
        out["fingers"] = int(_COUNT.get(m.group(1), m.group(1)))
    return out


def describe_stage(stage, scene, *, sim=None) -> StageFacts:
    """Facts of ``stage`` (a :class:`~dexforge.scene.config.StageConfig` or dict) in ``scene`` (SceneConfig).

    ``sim`` (a BatchSim of the scene), when given, supplies joint names and ranges.
    """
    from dexforge.actions import get_action

    st = stage if isinstance(stage, dict) else stage.model_dump(mode="json")
    name, instr, success = str(st.get("name") or ""), str(st.get("instruction") or ""), str(st.get("success") or "")
    method = str(st.get("method") or "RL")
    names = [o.name for o in scene.objects]
    act = classify_action(name, instr, method, strict=True)
    spec = get_action(act)
    tgt = st.get("target") or {}
    obj = None
    m = re.match(r"^\d+_[a-z]+_(.+)$", name)
    if m and m.group(1) in names:
        obj = m.group(1)
    obj = obj or find_object(instr, names) or tgt.get("object") or find_object(success, names)
    if obj is None and names:
        obj = names[0]
    dest = None
    if spec.uses_dest:
        rest = [n for n in names if n != obj]
        dest = find_object(success, rest) or find_object(instr, rest)
        if dest is None and spec.carries and tgt.get("object") not in (None, obj):
            dest = tgt.get("object")
    f = StageFacts(action=act, object=obj, dest=dest, has_target=bool(tgt))
    low = success.lower()
    spec.parse(f, low, parse_numbers(low))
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
        f.object_size = object_size(scene, obj)
    if dest is not None:
        f.dest_size = object_size(scene, dest)
        if spec.carries and tgt.get("object") == dest and f.dest_size is not None and "pos" not in tgt:
            off = tgt.get("offset") or [0.0, 0.0, 0.0]
            base = {"top": 1.0, "center": 0.5, "origin": 0.0}.get(str(tgt.get("anchor", "center")), 0.5)
            f.target_height = float(base * f.dest_size[2] + float(off[2]))
    return f
