"""Offline answers to IKER's prompts (``keypoint_program``, ``pose_program``), registered with ``fm``.

Both read the structured context :func:`dexforge.keypoints.programs.scene_context` builds (keypoints with
their objects, object metadata, object poses) and plan with :func:`dexforge.keypoints.planner.next_stage`;
the pose responder writes the same stage as a final pose of the moved object relative to the reference's
pose (position) and its own pose (orientation deltas in roll/pitch/yaw).
"""

from __future__ import annotations

import numpy as np

from dexforge.fm import FMRequest, register_responder
from dexforge.keypoints.planner import next_stage
from dexforge.keypoints.pose import mat_to_rpy, pose7_to_rpy6, target_pose_from_keypoints


def _ctx(req: FMRequest) -> dict:
    ctx = req.context or {}
    if "keypoints" not in ctx or "owners" not in ctx:
        raise ValueError(f"prompt '{req.prompt_id}': the heuristic backend needs context with 'keypoints' and "
                         "'owners' (dexforge.keypoints.programs.scene_context)")
    return ctx


def _block(code: str) -> str:
    return f"```python\n{code}```\n"


@register_responder("keypoint_program")
def answer_keypoint_program(req: FMRequest) -> str:
    ctx = _ctx(req)
    st = next_stage(req.variables["task"], ctx["keypoints"], ctx["owners"], ctx.get("objects", {}),
                    tol=float(ctx.get("tolerance", 0.05)), history=str(ctx.get("history_summary", "")))
    return _block(st.code)


@register_responder("pose_program")
def answer_pose_program(req: FMRequest) -> str:
    ctx = _ctx(req)
    kp = {k: np.asarray(v, float) for k, v in ctx["keypoints"].items()}
    st = next_stage(req.variables["task"], kp, ctx["owners"], ctx.get("objects", {}),
                    tol=float(ctx.get("tolerance", 0.05)))
    labels = {name: lab for lab, name in ctx["labels"].items()}
    if st.done or st.goal is None:
        first = next(iter(ctx["labels"]))
        return _block('def get_final_poses(object_poses):\n    """Every object is where the task wants it."""\n'
                      f'    return "{first}", False, object_poses\n')
    g = st.goal
    ids = [i for i, o in ctx["owners"].items() if o == g.mover]
    pose7 = np.asarray(ctx["poses7"][g.mover], float)
    tgt7 = target_pose_from_keypoints(pose7, np.array([kp[i] for i in ids]), np.array([st.targets[i] for i in ids]))
    cur6 = pose7_to_rpy6(pose7)
    from dexforge.utils.quat import quat_to_mat

    drpy = mat_to_rpy(quat_to_mat(tgt7[3:])) - cur6[3:]
    drpy = (drpy + np.pi) % (2 * np.pi) - np.pi
    ref = g.reference if g.reference in labels else None
    m = labels[g.mover]
    if ref is not None:
        dpos = tgt7[:3] - pose7_to_rpy6(np.asarray(ctx["poses7"][ref], float))[:3]
        pos = f'object_poses["{labels[ref]}"][:3] + np.array({np.round(dpos, 4).tolist()})'
    else:
        pos = f'object_poses["{m}"][:3] + np.array({np.round(tgt7[:3] - cur6[:3], 4).tolist()})'
    code = (f'def get_final_poses(object_poses):\n    """{g.describe()}; plan: {"; ".join(st.plan)}"""\n'
            f'    object_to_interact = "{m}"\n    grasp_mode = {bool(g.grasp)}\n'
            f'    new = object_poses["{m}"].copy()\n    new[:3] = {pos}\n'
            f'    new[3:] = object_poses["{m}"][3:] + np.array({np.round(drpy, 4).tolist()})\n'
            f'    object_poses["{m}"] = new\n    return object_to_interact, grasp_mode, object_poses\n')
    return _block(code)
