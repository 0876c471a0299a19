"""Asking the model for a keypoint program (or the pose baseline's program), running it, validating it.

Flow per stage: the ``keypoint_program`` prompt gets the overlay image, the instruction, the keypoint ids
with their objects, and the history (earlier stages' programs; their images go along as extra images).
The answer's code is checked by :func:`dexforge.sandbox.check_program` (static allow-list, then a trial run
in a resource-limited subprocess on the real keypoints), loaded in-process and run, then validated here:
the object exists, the indices are its keypoints, only they move, targets are finite and inside the
workspace. A failure goes back to the model with the error and the previous code (``fm.ask_code`` re-asks).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import dexforge.keypoints.responders  # noqa: F401  (registers the offline responders)
from dexforge.errors import ConfigError
from dexforge.fm.parsing import ask_code
from dexforge.keypoints.pose import pose7_to_rpy6, rpy6_to_pose7
from dexforge.sandbox import (
    NUMPY_ONLY,
    SandboxRejection,
    check_program,
    checks,
    compile_program,
    synthetic,
    trial_run,
    validate_source,
)

WORKSPACE = ((-0.4, 0.6), (-0.65, 0.65), (-0.02, 0.6))
"""(x, y, z) bounds (m) every target must lie in: the table top around the robot."""


@dataclass
class StageProgram:
    """One accepted program and what it asks for."""

    code: str
    done: bool
    object: str | None = None
    ids: list[str] = field(default_factory=list)
    """Keypoint ids of the moved object."""
    grasp: bool = False
    targets: dict[str, np.ndarray] = field(default_factory=dict)
    """Target position of each id in ``ids``."""
    target_pose: np.ndarray | None = None
    """Pose mode: the moved object's final pose [x, y, z, qw, qx, qy, qz]."""


def scene_context(kp: dict[str, np.ndarray], owners: dict[str, str], built, poses7: dict[str, np.ndarray],
                  *, tolerance: float = 0.05, history_summary: str = "") -> dict[str, Any]:
    """Structured facts for the offline responder (real models get the image and the prompt only)."""
    objects = {}
    for name, o in built.objects.items():
        info = o.info
        objects[name] = {"category": info.category, "size_m": list(info.size), "description": info.description,
                         "static": bool(o.free_qpos_adr is None or info.fixed_base)}
    labels = {str(i + 1): n for i, n in enumerate(built.objects)}
    return {"keypoints": {k: np.asarray(v, float).tolist() for k, v in kp.items()}, "owners": dict(owners),
            "objects": objects, "poses7": {n: np.asarray(p, float).tolist() for n, p in poses7.items()},
            "labels": labels, "tolerance": tolerance, "history_summary": history_summary}


def _in_workspace(name: str, p: np.ndarray) -> None:
    for ax, (lo, hi), v in zip("xyz", WORKSPACE, p, strict=True):
        if not lo <= float(v) <= hi:
            raise SandboxRejection(f"{name} {ax} = {float(v):.3f} m is outside the workspace [{lo}, {hi}]; "
                                   "targets must stay on the table in reach of the robot", stage="output")


def validate_keypoint_result(result, kp: dict[str, np.ndarray], owners: dict[str, str]) -> StageProgram | None:
    """Check a ``get_interaction_data`` result beyond the sandbox contract (object, ownership, workspace)."""
    if result is None:
        return None
    obj, ids, grasp, out = result
    ids = [str(i) for i in (ids if isinstance(ids, (list, tuple)) else [ids])]
    names = sorted(set(owners.values()))
    if str(obj) not in names:
        raise SandboxRejection(f"object_to_interact {obj!r} is not an object with keypoints ({', '.join(names)})",
                               stage="output")
    wrong = [i for i in ids if owners.get(i) != str(obj)]
    if wrong:
        raise SandboxRejection(f"keypoint(s) {wrong} in keypoint_indices_to_interact are not on {obj!r} "
                               f"(its keypoints: {[k for k, o in owners.items() if o == str(obj)]})", stage="output")
    if owners.get(ids[0]) == "table" or str(obj) == "table":
        raise SandboxRejection("the table cannot be moved", stage="output")
    targets = {}
    for i in ids:
        p = np.asarray(out[i], dtype=float)
        if not np.all(np.isfinite(p)):
            raise SandboxRejection(f"keypoint {i!r} target is not finite", stage="output")
        _in_workspace(f"keypoint {i!r} target", p)
        targets[i] = p
    moved = max(float(np.linalg.norm(targets[i] - kp[i])) for i in ids)
    if moved > 1.0:
        raise SandboxRejection(f"keypoints of {obj!r} would move {moved:.2f} m (more than 1 m)", stage="output")
    return StageProgram(code="", done=False, object=str(obj), ids=ids, grasp=bool(grasp), targets=targets)


def ask_keypoint_program(client, instruction: str, kp: dict[str, np.ndarray], owners: dict[str, str], built,
                         poses7: dict[str, np.ndarray], *, image=None, history: list[dict] | None = None,
                         tolerance: float = 0.05, max_attempts: int = 3) -> StageProgram:
    """One stage's program: asked, sandbox-checked, run and validated (re-asked with the error on failure)."""
    history = history or []
    hist_text = "; ".join(f"stage {n + 1}: moved {h.get('object')} ({'grasp' if h.get('grasp') else 'push'}), "
                          f"{'succeeded' if h.get('success') else 'not reached'}" for n, h in enumerate(history))
    ids_text = ", ".join(f"{k} ({owners[k]})" for k in kp)
    images = [h["image"] for h in history if h.get("image") is not None] + ([image] if image is not None else [])
    variables = {"task": instruction, "keypoint_ids": ids_text,
                 "history": ("\n".join(f"--- stage {n + 1} program ---\n{h['code']}" for n, h in enumerate(history))
                             or "none: this is the first stage")}
    ctx = scene_context(kp, owners, built, poses7, tolerance=tolerance, history_summary=hist_text)
    holder: dict[str, Any] = {}

    def validate(code: str) -> None:
        chk = check_program(code, "keypoint", keypoints=kp)
        if not chk.accepted:
            raise SandboxRejection(chk.reason, stage=chk.stage)
        fn = compile_program(code, "keypoint")
        holder["result"] = validate_keypoint_result(fn({k: v.copy() for k, v in kp.items()}), kp, owners)

    code = ask_code(client, "keypoint_program", variables, validate=validate, max_attempts=max_attempts,
                    images=images, context=ctx, required=["get_interaction_data"])
    res = holder["result"]
    if res is None:
        return StageProgram(code=code, done=True)
    res.code = code
    return res


def ask_pose_program(client, instruction: str, kp: dict[str, np.ndarray], owners: dict[str, str], built,
                     poses7: dict[str, np.ndarray], *, image=None, tolerance: float = 0.05,
                     max_attempts: int = 3) -> StageProgram:
    """The pose baseline: ``get_final_poses(object_poses)`` over labelled [x, y, z, r, p, y] poses."""
    ctx = scene_context(kp, owners, built, poses7, tolerance=tolerance)
    labels = ctx["labels"]
    poses6 = {lab: pose7_to_rpy6(np.asarray(poses7[name], float)) for lab, name in labels.items()}
    holder: dict[str, Any] = {}

    def validate(code: str) -> None:
        # static allow-list, then a trial run in the limited subprocess on the real labelled poses
        validate_source(code, required={"get_final_poses": 1}, allowed_modules=NUMPY_ONLY)
        trial_run(code, "get_final_poses", functools.partial(synthetic.pose_inputs, poses6),
                  check=functools.partial(checks.check_pose, original=poses6), allowed_modules=NUMPY_ONLY)
        fn = compile_program(code, "pose")
        result = fn({k: v.copy() for k, v in poses6.items()})
        if not (isinstance(result, tuple) and len(result) == 3):
            raise SandboxRejection("get_final_poses must return (object_to_interact, grasp_mode, object_poses)")
        lab, grasp, out = result
        if str(lab) not in labels:
            raise SandboxRejection(f"object_to_interact {lab!r} is not one of the labels {sorted(labels)}")
        name = labels[str(lab)]
        if built.objects[name].free_qpos_adr is None:
            raise SandboxRejection(f"object {lab!r} ({name}) is fixed and cannot move")
        p6 = np.asarray(out[str(lab)], dtype=float)
        if p6.shape != (6,) or not np.all(np.isfinite(p6)):
            raise SandboxRejection(f"object_poses[{lab!r}] must be 6 finite numbers [x, y, z, roll, pitch, yaw]")
        _in_workspace(f"object {lab!r} final position", p6[:3])
        holder["prog"] = StageProgram(code="", done=False, object=name,
                                      ids=[k for k, o in owners.items() if o == name], grasp=bool(grasp),
                                      target_pose=rpy6_to_pose7(p6))

    code = ask_code(client, "pose_program", {"task": instruction, "object_labels": ", ".join(
        f"{lab} ({name})" for lab, name in labels.items())}, validate=validate, max_attempts=max_attempts,
        images=[image] if image is not None else [], context=ctx, required=["get_final_poses"])
    prog = holder["prog"]
    prog.code = code
    if not prog.ids:
        raise ConfigError(f"object {prog.object!r} has no keypoints in view", "pose_program")
    return prog
