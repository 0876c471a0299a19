"""Subtask decomposition: a proposal + scene -> ``stages`` (instruction, method, control_joint, target, success).

Stage target schema (motion-planning stages; resolved by :mod:`dexforge.control.targets`)::

    target:
      object: apple          # scene object name (required)
      anchor: top            # center | top | origin  (default center) -- or:
      handle: door_hinge     # articulated joint whose handle body is the anchor -- or:
      site: activation       # functional site of the object
      offset: [0, 0, 0.10]   # world-frame metres added to the anchor
      approach: top          # top | side | front: palm normal straight down / sideways / from the robot

``method`` is ``motion_planning`` for collision-free reaching and transport, ``RL`` for contact-rich
work; ``control_joint`` freezes what a stage does not need (``arm``, ``hand``, ``both``, ``three_finger``,
``arm_two_finger``, ``lift_inspire``). ``success`` is one measurable sentence. Unknown extra keys are kept.
"""

from __future__ import annotations

from dexforge.scene.config import CONTROL_MODES, STAGE_METHODS, SceneConfig, StageConfig
from dexforge.tasks.errors import TaskGenError
from dexforge.tasks.proposal import Proposal

APPROACHES = ("top", "side", "front")
ANCHORS = ("center", "top", "origin")


def _obj(scene: dict, name: str) -> dict:
    for o in scene.get("objects", []):
        if o["name"] == name:
            return o
    raise KeyError(name)


def step_action(verb: str, target: str | None, text: str, articulated: bool) -> str:
    """The registered action (:data:`dexforge.actions.ACTIONS`) a proposal step means: ``rotate`` toward a
    destination, or "pour / tilt / upside down", is ``pour``; ``push`` / ``close`` of an articulated part is
    ``close``; a verb the registry lacks is classified from the step's sentence."""
    from dexforge.actions import ACTIONS, load_actions
    from dexforge.actions.facts import classify_action

    load_actions()
    low = text.lower()
    if verb == "rotate" and (target or any(w in low for w in ("pour", "tilt", "upside down"))):
        return "pour"
    if verb in ("close", "push") and articulated:
        return "close"
    if verb in ACTIONS:
        return verb
    return classify_action("", text or verb)


def offline_stages(proposal: dict, scene: dict, objects: dict[str, dict], robot: dict) -> list[dict]:
    """Rule-based decomposition used by the heuristic ``task_decompose`` responder: each proposal step
    becomes the stage its action module writes (:meth:`dexforge.actions.base.Action.decompose`)."""
    from dexforge.actions import StepContext, get_action

    stages: list[dict] = []
    asset_of = {o["name"]: o["asset"] for o in proposal["objects"]}
    steps = proposal["steps"]
    for i, s in enumerate(steps):
        verb, name, tgt = s["action"], s["object"], s.get("target")
        info = objects[asset_of[name]]
        oc = _obj(scene, name)
        size = [v * float(oc.get("scale", 1.0)) for v in info["size_m"]]
        ctx = StepContext(index=i, verb=verb, object=name, target=tgt, text=str(s.get("text") or ""), info=info,
                          size=size, pos=list(oc["pos"]), robot=robot,
                          target_info=objects.get(asset_of.get(tgt, "")) if tgt else None,
                          next_verb=steps[i + 1]["action"] if i + 1 < len(steps) else None)
        act = step_action(verb, tgt, ctx.text, bool(ctx.joints))
        st: dict = {"name": f"{i:02d}_{act}_{name}", "instruction": ctx.text or f"{verb} the {ctx.word}"}
        st.update(get_action(act).decompose(ctx))
        stages.append(st)
    return stages


def validate_stages(stages, cfg: SceneConfig) -> list[StageConfig]:
    """Typed stages; raises ValueError naming ``stages[i].field`` on the first problem."""
    if isinstance(stages, dict) and "stages" in stages:
        stages = stages["stages"]
    if not isinstance(stages, list) or not stages:
        raise ValueError("expected a non-empty list under 'stages:'")
    names = {o.name for o in cfg.objects}
    out = []
    for i, st in enumerate(stages):
        if not isinstance(st, dict):
            raise ValueError(f"stages[{i}]: must be a mapping")
        if st.get("method") not in STAGE_METHODS:
            raise ValueError(f"stages[{i}].method: must be one of {', '.join(STAGE_METHODS)}")
        if st.get("control_joint") not in CONTROL_MODES:
            raise ValueError(f"stages[{i}].control_joint: must be one of {', '.join(CONTROL_MODES)}")
        if not str(st.get("instruction", "")).strip():
            raise ValueError(f"stages[{i}].instruction: must be a non-empty sentence")
        if not str(st.get("success", "")).strip():
            raise ValueError(f"stages[{i}].success: describe the stage's success condition")
        tgt = st.get("target")
        if st["method"] == "motion_planning":
            if not isinstance(tgt, dict) or "object" not in tgt:
                raise ValueError(f"stages[{i}].target: a motion_planning stage needs a target with 'object'")
        if isinstance(tgt, dict):
            if "object" in tgt and tgt["object"] not in names:
                raise ValueError(f"stages[{i}].target.object: '{tgt['object']}' is not a scene object "
                                 f"({', '.join(sorted(names))})")
            if "offset" in tgt and (not isinstance(tgt["offset"], list | tuple) or len(tgt["offset"]) != 3):
                raise ValueError(f"stages[{i}].target.offset: must be [dx, dy, dz] in metres")
            if tgt.get("approach", "top") not in APPROACHES:
                raise ValueError(f"stages[{i}].target.approach: must be one of {', '.join(APPROACHES)}")
            if tgt.get("anchor", "center") not in ANCHORS:
                raise ValueError(f"stages[{i}].target.anchor: must be one of {', '.join(ANCHORS)}")
        out.append(StageConfig.model_validate(st))
    return out


def decompose(client, proposal: Proposal, cfg: SceneConfig, *, objects: dict[str, dict], robot: dict,
              max_attempts: int = 3) -> list[StageConfig]:
    """Ask ``task_decompose`` and validate; re-asks with the error on bad stages."""
    from dexforge.fm import FMParseError, ask_yaml
    from dexforge.scene.io import dump_scene

    scene_dict = cfg.model_dump(mode="json", exclude_none=True)
    steps = "; ".join(f"{s.action} {s.object}" + (f" -> {s.target}" if s.target else "") + f" [{s.control_mode}]"
                      for s in proposal.steps)
    result: list[StageConfig] = []

    def _check(value):
        result[:] = validate_stages(value, cfg)

    try:
        ask_yaml(client, "task_decompose",
                 {"task_description": proposal.description, "scene_yaml": dump_scene(cfg), "proposal_steps": steps},
                 validate=_check, max_attempts=max_attempts,
                 context={"proposal": proposal.model_dump(mode="json"), "scene": scene_dict, "objects": objects,
                          "robot": robot})
    except FMParseError as exc:
        raise TaskGenError(f"task decomposition failed: {exc.reason}") from None
    return result
