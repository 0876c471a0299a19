"""Kinematic feasibility in the refine loop: an IK solution and a collision-free arm plan to every stage target.

A scene can pass every physical check and still be impossible for the arm: ``dexforge run "open the
microwave door"`` placed the microwave at the table's edge and its approach stage found no plan in any world.
Before training starts, :func:`check_feasibility` plans (with :mod:`dexforge.control.motion_planning`, the
planner the run uses) from the home pose to the palm goal of every motion-planning stage:

* an approach before a grasp plans, as the run does, to the grasp pose backed off ``STANDOFF_M`` along the
  palm normal (:func:`dexforge.control.primitives.grasp_pose`), at the object's handle when it has joints
  (the run's ``actions.goals.grasp_target`` adds the stage joint's handle the same way);
* a carry (``move`` of a held object) plans to the palm pose that puts the held object's grasp at the
  destination point, ignoring the held object and the destination;
* any other target plans to the target pose itself (:func:`dexforge.control.targets.resolve_target_pose`).

Each goal becomes a ``feasible`` :class:`~dexforge.tasks.checks.Check`. The offline critic turns a failure into
move / rotate directives (:func:`feasibility_directives`): it tries spots closer to the robot's forward axis
and base (articulated objects turned to face the robot) and keeps the first that passes every physical
check and this one. A feasible round costs about a second; an infeasible one up to a minute (candidates).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import numpy as np

from dexforge.scene.config import RandomizationConfig, SceneConfig
from dexforge.tasks.checks import Check, SceneReport

FEASIBLE = "feasible"
"""Name of the check (next to :data:`dexforge.tasks.checks.CHECK_NAMES`)."""
STANDOFF_M = 0.08
"""Pre-grasp stand-off (m) of the run's approach plan (``dexforge.actions.goals.STANDOFF``)."""
PLAN_TIME_S = 5.0
"""Planner budget (s) per stage target, the run planner's default (``PlannerConfig.time_limit``). The budget is
wall time: at 2 s the same scene planned on a quiet machine and failed at load 12. A feasible target
usually plans in well under a second, so the budget is spent only on failures."""
IK_RESTARTS = 6
"""Random IK restarts per target (the run's planner uses 12)."""
MAX_CANDIDATES = 8
"""Largest number of relocations the offline critic tries for one infeasible object."""


def stage_targets(stages: Sequence) -> list[dict]:
    """``[{stage, kind, target, held}]`` for every motion-planning stage with a target.

    ``kind`` is ``grasp`` (an approach followed by a grasp), ``carry`` (a move while an object is held) or
    ``pose``; ``held`` names the held object of a carry.
    """
    out: list[dict] = []
    held: str | None = None
    items = [s if isinstance(s, dict) else s.model_dump(mode="json", exclude_none=True) for s in stages]
    for i, st in enumerate(items):
        words = f"{st.get('name', '')} {st.get('instruction', '')}".lower()
        act = _action(st)
        if act == "grasp":
            held = _object_of(st, items[i - 1] if i else None)
        elif act == "release":
            held = None
        tgt = st.get("target")
        if st.get("method") != "motion_planning" or not isinstance(tgt, dict) or "object" not in tgt:
            continue
        nxt = _action(items[i + 1]) if i + 1 < len(items) else ""
        if act == "approach" and nxt == "grasp":
            kind = "grasp"
        elif held and held != tgt["object"] and re.search(r"\b(move|carry|transport|place|put)\b", words):
            kind = "carry"
        else:
            kind = "pose"
        out.append({"stage": st.get("name", f"stage_{i}"), "kind": kind, "target": dict(tgt),
                    "held": held if kind == "carry" else None})
    return out


def _action(st: dict) -> str:
    m = re.match(r"\d+_([a-z]+)", str(st.get("name", "")))
    if m:
        return m.group(1)
    first = str(st.get("instruction", "")).split()
    return first[0].lower() if first else ""


def _object_of(st: dict, prev: dict | None) -> str | None:
    tgt = st.get("target") or (prev or {}).get("target") or {}
    if isinstance(tgt, dict) and tgt.get("object"):
        return str(tgt["object"])
    m = re.match(r"\d+_[a-z]+_(.+)", str(st.get("name", "")))
    return m.group(1) if m else None


def _goal(sim, item: dict):
    """(pos [3], quat [4], ignore_objects) of one stage target in world 0 of ``sim``."""
    from dexforge.control.primitives import grasp_pose
    from dexforge.control.targets import resolve_target_pose

    tgt = dict(item["target"])
    if item["kind"] == "grasp":
        obj = str(tgt["object"])
        joints = list(sim.joint_names(obj)) if obj in sim.layout.objects else []
        if joints and "handle" not in tgt:  # as the run does (actions.goals.grasp_target + the stage facts' joint)
            lay = sim.layout.objects[obj]
            tgt["handle"] = next((j for j, jl in lay.joints.items() if jl.handle_body_id is not None), joints[0])
        pos, quat = grasp_pose(sim, 0, tgt, standoff=STANDOFF_M)
        return pos, quat, list(tgt.get("ignore_objects", ()))
    if item["kind"] == "carry" and item.get("held"):
        held = item["held"]
        gpos, gquat = grasp_pose(sim, 0, {"object": held, "anchor": "center", "approach": "top"})
        point, _ = resolve_target_pose(sim.scene, sim.world_data(0), tgt)
        obj = sim.object_pos(held)[0]
        return point + (gpos - obj), gquat, [held, str(tgt["object"])]
    pos, quat = resolve_target_pose(sim.scene, sim.world_data(0), tgt)
    return pos, quat, list(tgt.get("ignore_objects", ()))


def check_feasibility(cfg: SceneConfig, targets: list[dict], *, time_limit: float = PLAN_TIME_S,
                      built=None) -> list[Check]:
    """One ``feasible`` check per stage target: IK + collision-free plan from the home pose (world 0)."""
    from dexforge.control.motion_planning import IKConfig, PlannerConfig, PlanningError, plan_to_pose
    from dexforge.errors import DexforgeError
    from dexforge.scene.builder import build_scene
    from dexforge.sim import BatchSim

    if not targets:
        return []
    built = built or build_scene(cfg)
    sim = BatchSim.from_scene(built, 1, randomization=RandomizationConfig())
    sim.reset()
    data = sim.world_data(0)
    out = []
    for item in targets:
        obj = str(item["target"]["object"])
        desc = f"stage {item['stage']} ({item['kind']} goal at the {obj.replace('_', ' ')})"
        try:
            pos, quat, ignore = _goal(sim, item)
            plan = plan_to_pose(built, data, pos, quat, ignore_objects=ignore, target_desc=desc,
                                config=PlannerConfig(time_limit=time_limit),
                                ik_config=IKConfig(restarts=IK_RESTARTS))
        except PlanningError as exc:
            out.append(Check(FEASIBLE, obj, False, None, "IK solution and collision-free arm plan from home",
                             f"{desc}: {exc.reason}: {exc}",
                             {"stage": item["stage"], "reason": exc.reason, "kind": item["kind"]}))
            continue
        except DexforgeError as exc:
            out.append(Check(FEASIBLE, obj, False, None, "IK solution and collision-free arm plan from home",
                             f"{desc}: bad target: {exc}", {"stage": item["stage"], "reason": "bad_target",
                                                            "kind": item["kind"]}))
            continue
        out.append(Check(FEASIBLE, obj, True, float(plan.planning_time_s), "IK solution and collision-free arm "
                         "plan from home", f"{desc}: {plan.planner} plan of {len(plan.positions)} steps, IK "
                         f"residual {plan.ik.pos_error * 100:.1f} cm",
                         {"stage": item["stage"], "reason": None, "kind": item["kind"],
                          "goal_pos": [round(float(v), 4) for v in pos]}))
    return out


# ------------------------------------------------------------------------------------- offline critic


def _yaw_deg(quat) -> float:
    w, x, y, z = (float(v) for v in quat)
    return math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def _candidates(cfg: SceneConfig, name: str, articulated: bool) -> list[tuple[float, float, float]]:
    """(dx, dy, dyaw_deg) relocations toward the robot's forward axis and base, smallest first."""
    o = cfg.object(name)
    base = np.asarray(cfg.robot.base_pos[:2], dtype=float)
    fwd_yaw = _yaw_deg(cfg.robot.base_quat)
    rel = np.asarray(o.pos[:2], dtype=float) - base
    dist = float(np.linalg.norm(rel))
    bearing = math.degrees(math.atan2(rel[1], rel[0])) - fwd_yaw
    out = []
    for fb in (0.6, 0.3, 0.0, 1.0):
        for dd in (0.0, -0.06, 0.06, -0.12):
            if fb == 1.0 and dd == 0.0:
                continue
            b = math.radians(fwd_yaw + bearing * fb)
            d = max(0.3, dist + dd)
            xy = base + d * np.array([math.cos(b), math.sin(b)])
            dyaw = 0.0
            if articulated:  # keep its front facing the robot, as the placement solver set it up
                dyaw = math.degrees(b) - math.degrees(math.atan2(rel[1], rel[0]))
            out.append((float(xy[0] - o.pos[0]), float(xy[1] - o.pos[1]), dyaw))
    out.sort(key=lambda c: math.hypot(c[0], c[1]))
    return out[:MAX_CANDIDATES]


def feasibility_directives(cfg: SceneConfig, report: SceneReport, targets: list[dict],
                           joint_requirements: dict[str, str] | None = None) -> tuple[list, list[dict]]:
    """(directives, tried): move / rotate each infeasible object to the nearest spot that passes every check.

    ``tried`` records every candidate (directives, physical pass, feasible pass) for ``refine.json``.
    """
    from dexforge.assets.objects import OBJECTS
    from dexforge.tasks.checks import run_checks
    from dexforge.tasks.directives import Directive, apply_directives

    bad = list(dict.fromkeys(c.object for c in report.failures if c.name == FEASIBLE))
    chosen: list = []
    tried: list[dict] = []
    cur = cfg
    for name in bad:
        oc = cur.object(name)
        articulated = oc.asset in OBJECTS and bool(OBJECTS.get(oc.asset).info.joints)
        for dx, dy, dyaw in _candidates(cur, name, articulated):
            ds = [Directive(name, "move_x", round(dx, 3)), Directive(name, "move_y", round(dy, 3))]
            if abs(dyaw) > 0.5:
                ds.append(Directive(name, "rotate_z", round(dyaw, 1)))
            cand = apply_directives(cur, ds)
            phys = run_checks(cand, joint_requirements=joint_requirements or {}, settle=False)
            rec = {"object": name, "directives": [str(d) for d in ds], "physical": phys.passed, "feasible": None}
            if phys.passed:
                feas = check_feasibility(cand, targets)
                rec["feasible"] = all(c.passed for c in feas)
            tried.append(rec)
            if rec["feasible"]:
                chosen += ds
                cur = cand
                break
    return chosen, tried
