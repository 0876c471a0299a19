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

import math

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


def offline_stages(proposal: dict, scene: dict, objects: dict[str, dict], robot: dict) -> list[dict]:
    """Rule-based decomposition used by the heuristic ``task_decompose`` responder."""
    groups = set(robot.get("joint_groups", ()))
    n_fingers = int(robot.get("num_fingers", 5))
    stages: list[dict] = []
    asset_of = {o["name"]: o["asset"] for o in proposal["objects"]}
    base = robot.get("base_pos", [-0.5, 0.0, 0.0])
    for i, s in enumerate(proposal["steps"]):
        act, name, tgt = s["action"], s["object"], s.get("target")
        info = objects[asset_of[name]]
        size = [v * float(_obj(scene, name).get("scale", 1.0)) for v in info["size_m"]]
        joints = info.get("articulated_joints") or []
        handle_joint = next((j["name"] for j in joints if j.get("handle")), None)
        word = name.replace("_", " ")
        st: dict = {"name": f"{i:02d}_{act}_{name}", "instruction": s.get("text") or f"{act} the {word}"}
        if act == "approach":
            st.update(method="motion_planning", control_joint="arm")
            if handle_joint and info["kind"] != "functional":
                pos = _obj(scene, name)["pos"]
                d = [base[0] - pos[0], base[1] - pos[1]]
                n = math.hypot(*d) or 1.0
                st["target"] = {"object": name, "handle": handle_joint,
                                "offset": [round(0.08 * d[0] / n, 3), round(0.08 * d[1] / n, 3), 0.0],
                                "approach": "front"}
                st["success"] = f"palm within 0.03 m of the pre-grasp pose 0.08 m in front of the {word} handle"
            else:
                tall = size[2] > 1.5 * max(size[0], size[1])
                st["target"] = ({"object": name, "anchor": "center", "offset": [0.0, 0.0, 0.0], "approach": "side"}
                                if tall else
                                {"object": name, "anchor": "top", "offset": [0.0, 0.0, 0.10], "approach": "top"})
                st["success"] = f"palm within 0.03 m and 15 degrees of the pre-grasp pose at the {word}"
        elif act == "grasp":
            thin = min(size) < 0.025 or max(size) < 0.05
            mode = "three_finger" if thin and n_fingers >= 3 else "hand"
            st.update(method="RL", control_joint=mode,
                      success=f"at least three fingertips touch the {word}" + (" handle" if joints and info["kind"] != "functional" else "")
                      + " and it does not slip for 0.5 s")
        elif act == "lift":
            st.update(method="RL", control_joint="lift_inspire" if "wrist_lift" in groups else "both",
                      success=f"the {word} is 0.10 m above its start while held")
        elif act == "move":
            dest = tgt or name
            st.update(method="motion_planning", control_joint="arm",
                      target={"object": dest, "anchor": "top", "offset": [0.0, 0.0, 0.12], "approach": "top"},
                      success=f"the {word} is held within 0.04 m (horizontally) above the {dest.replace('_', ' ')}")
        elif act == "release":
            st.update(method="RL", control_joint="hand",
                      success=f"the {word} rests " + (f"in/on the {tgt.replace('_', ' ')}" if tgt else "on the table")
                      + " and no fingertip touches it")
        elif act in ("open", "pull"):
            slide = any(j["type"] == "slide" for j in joints)
            st.update(method="RL", control_joint="arm_two_finger" if slide else "both",
                      success=f"{handle_joint or 'the joint'} of the {word} is at least 60% open")
        elif act in ("close", "push") and joints:
            st.update(method="RL", control_joint="arm",
                      success=f"{handle_joint or 'the joint'} of the {word} is within 5% of closed")
        elif act == "push":
            st.update(method="RL", control_joint="arm",
                      success=f"the {word} is within 0.10 m of the {(tgt or 'goal').replace('_', ' ')} without being lifted")
        elif act == "rotate":
            if tgt:  # pouring: wrist rotation with the grip held
                st.update(method="RL", control_joint="both",
                          success=f"the {word} is tilted more than 90 degrees above the {tgt.replace('_', ' ')}")
            else:
                st.update(method="RL", control_joint="hand",
                          success=f"the {word} turned at least 90 degrees about the vertical while held")
        elif act == "press":
            st.update(method="RL", control_joint="three_finger" if n_fingers >= 3 else "hand",
                      success=f"the {info.get('activation_joint', 'button')} of the {word} passes its activation threshold")
        else:
            st.update(method="RL", control_joint="both", success=f"{act} of the {word} completed")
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
