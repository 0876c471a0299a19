"""Kinematic feasibility in the refine loop: an IK solution and a collision-free arm plan to every stage target.

A scene can pass every physical check and still be impossible for the arm: ``dexforge run "open the
microwave door"`` placed the microwave at the table's edge and its approach stage found no plan in any world.
Before training starts, :func:`check_feasibility` plans (with :mod:`dexforge.control.motion_planning`, the
planner the run uses) from the home pose to the palm goal of every motion-planning stage:

* an approach before a grasp plans, as the run does, to the grasp pose backed off ``STANDOFF_M`` along the
  palm normal (:func:`dexforge.control.grasp_pose.grasp_pose`), at the object's handle when it has joints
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

from dexforge.control.targets import POSE_FAMILY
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
FARTHER_M = (0.12, 0.18)
"""Metres an articulated object is also tried farther from the base (same bearing), after the closer spots:
an open drawer 0.70 m from the ``franka_leap`` base put its handle 0.30 m and the pre-grasp pose in front
of it 0.22 m from the base, where no palm variant has a collision-free IK solution (the arm folds onto its
own base links)."""
ARTICULATE = ("open", "pull", "close")
"""Actions whose end pose (the part at its goal) is checked too: on ``franka_leap`` a drawer whose handle
approach was feasible stalled at 45 % open (60 % needed) with the palm 0.35 m from the base."""
OPEN_FRACTION = 0.6
"""Goal fraction of an open / pull stage whose success sentence names none (the action's default)."""
RETRY_REASONS = ("ik_failed", "goal_in_collision")
"""Planning failures after which the next palm variant of :data:`dexforge.control.targets.POSE_FAMILY` is
tried: the goal pose itself has no collision-free IK solution. A goal with a solution but no path
(``no_plan``: the microwave at the table's edge) is the placement's fault and is relocated; a start in
collision or a bad target is not the palm's fault either (and each ``no_plan`` costs the planner's 5 s)."""


def stage_targets(stages: Sequence, *, articulate: bool = False) -> list[dict]:
    """``[{stage, kind, target, held}]`` for every motion-planning stage with a target.

    ``kind`` is ``grasp`` (an approach followed by a grasp), ``carry`` (a move while an object is held),
    ``pose``, or (with ``articulate``, as the generator asks) ``articulate``: an RL open / pull / close stage
    after an approach to a handle, checked at the palm pose where the part's motion ends (the joint at the
    success sentence's fraction, ``fraction``; ``closing`` for close; ``grasped`` when the handle is held);
    ``held`` names the held object of a carry.
    """
    out: list[dict] = []
    held: str | None = None
    last_handle: dict | None = None  # the handle target of the latest approach (open / pull / close act on it)
    held_handle = False
    items = [s if isinstance(s, dict) else s.model_dump(mode="json", exclude_none=True) for s in stages]
    for i, st in enumerate(items):
        words = f"{st.get('name', '')} {st.get('instruction', '')}".lower()
        act = _action(st)
        if act == "grasp":
            held = _object_of(st, items[i - 1] if i else None)
            held_handle = last_handle is not None and held == last_handle.get("object")
        elif act == "release":
            held = None
        tgt = st.get("target")
        if articulate and act in ARTICULATE and last_handle is not None:  # the palm where the part's motion ends
            m = re.search(r"(\d+(?:\.\d+)?)\s*%", str(st.get("success", "")))
            frac = float(m.group(1)) / 100.0 if m else (0.0 if act == "close" else OPEN_FRACTION)
            out.append({"stage": st.get("name", f"stage_{i}"), "kind": "articulate", "target": dict(last_handle),
                        "held": None, "closing": act == "close", "fraction": frac, "grasped": held_handle})
        if st.get("method") != "motion_planning" or not isinstance(tgt, dict) or "object" not in tgt:
            continue
        if tgt.get("handle") not in (None, False):
            last_handle = {k: v for k, v in tgt.items() if k in ("object", "handle", "approach")}
            held_handle = False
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
    from dexforge.control.grasp_pose import grasp_pose
    from dexforge.control.targets import resolve_target_pose

    tgt = dict(item["target"])
    if item["kind"] == "articulate":  # the world's data already holds the part at its goal
        ignore = [str(tgt["object"])]
        if item.get("grasped"):
            pos, quat = grasp_pose(sim, 0, tgt)
            return pos, quat, ignore
        pos, quat = resolve_target_pose(sim.scene, sim.world_data(0), tgt)
        return pos, quat, ignore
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


def _has_joints(sim, obj: str) -> bool:
    return obj in sim.layout.objects and bool(sim.layout.objects[obj].joints)


def _set_part_goal(sim, item: dict):
    """Put world 0's part at the goal of an ``articulate`` item; returns the function that undoes it."""
    import mujoco

    obj = str(item["target"]["object"])
    joint = item["target"].get("handle")
    lay = sim.layout.objects[obj]
    if not isinstance(joint, str) or joint not in lay.joints:
        joint = next(j for j, jl in lay.joints.items() if jl.handle_body_id is not None)
    lo, hi = (float(v) for v in sim.joint_limits(obj, joint))
    frac = min(max(float(item.get("fraction", OPEN_FRACTION)), 0.0), 1.0)
    goal = lo + frac * (hi - lo)
    saved = sim.get_state()  # [1, S] (mjSTATE_INTEGRATION: time, then qpos)
    state = saved.copy()
    state[0, mujoco.mj_stateSize(sim.model, mujoco.mjtState.mjSTATE_TIME) + lay.joints[joint].qpos_adr] = goal
    sim.set_state(state)
    return lambda: sim.set_state(saved)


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
    handle_variant: dict[str, tuple[float, float]] = {}  # object -> palm variant of its handle approach
    for item in targets:
        obj = str(item["target"]["object"])
        desc = f"stage {item['stage']} ({item['kind']} goal at the {obj.replace('_', ' ')})"
        restore = _set_part_goal(sim, item) if item["kind"] == "articulate" else None
        # free-object grasps keep the plain frame (their grasp geometry is tuned for it): with a palm variant
        # (turned 90 deg, pitched 20 deg) the water bottle's side grasp on ur10e_shadow failed in every world
        # (0/64) where relocating the bottle had kept the plain frame (7/8); the critic relocates them instead
        free_grasp = item["kind"] == "grasp" and item["target"].get("handle") in (None, False) and not _has_joints(
            sim, obj)
        fixed = (item["kind"] == "carry" or free_grasp
                 or any(k in item["target"] for k in ("quat", "yaw", "pitch")))
        variants = [None] if fixed else list(POSE_FAMILY)
        if item["kind"] == "articulate":  # the hand keeps the orientation its approach chose while the part moves
            variants = [handle_variant.get(obj, (0.0, 0.0))]
        first_exc: Exception | None = None
        plan = variant = pos = None
        for variant in variants:
            it = item if variant in (None, (0.0, 0.0)) else {
                **item, "target": {**item["target"], "yaw": variant[0], "pitch": variant[1]}}
            try:
                pos, quat, ignore = _goal(sim, it)
                plan = plan_to_pose(built, sim.world_data(0) if restore else data, pos, quat, ignore_objects=ignore,
                                    target_desc=desc,
                                    config=PlannerConfig(time_limit=time_limit),
                                    ik_config=IKConfig(restarts=IK_RESTARTS))
                break
            except (PlanningError, DexforgeError) as exc:
                first_exc = first_exc or exc
                if not isinstance(exc, PlanningError) or exc.reason not in RETRY_REASONS:
                    break
        if restore is not None:
            restore()
        if plan is None:
            if isinstance(first_exc, PlanningError):
                out.append(Check(FEASIBLE, obj, False, None, "IK solution and collision-free arm plan from home",
                                 f"{desc}: {first_exc.reason}: {first_exc}" + (
                                     f" (and with {len(variants) - 1} palm variants, targets.POSE_FAMILY)"
                                     if len(variants) > 1 else ""),
                                 {"stage": item["stage"], "reason": first_exc.reason, "kind": item["kind"]}))
            else:
                out.append(Check(FEASIBLE, obj, False, None, "IK solution and collision-free arm plan from home",
                                 f"{desc}: bad target: {first_exc}", {"stage": item["stage"], "reason": "bad_target",
                                                                      "kind": item["kind"]}))
            continue
        if item["target"].get("handle") not in (None, False) and item["kind"] != "articulate":
            handle_variant[obj] = variant or (0.0, 0.0)
        data_out = {"stage": item["stage"], "reason": None, "kind": item["kind"],
                    "goal_pos": [round(float(v), 4) for v in pos]}
        note = ""
        if variant not in (None, (0.0, 0.0)) and item["kind"] != "articulate":
            data_out["pose"] = {"yaw": round(float(variant[0]), 4), "pitch": round(float(variant[1]), 4)}
            note = (f" with the palm turned {math.degrees(variant[0]):.0f} deg about its normal and pitched "
                    f"{math.degrees(variant[1]):.0f} deg down")
        out.append(Check(FEASIBLE, obj, True, float(plan.planning_time_s), "IK solution and collision-free arm "
                         "plan from home", f"{desc}: {plan.planner} plan of {len(plan.positions)} steps, IK "
                         f"residual {plan.ik.pos_error * 100:.1f} cm{note}", data_out))
    return out


def pose_variants(checks: Sequence) -> dict[str, dict]:
    """``{stage name: {"yaw", "pitch"}}`` of the passed ``feasible`` checks that needed a palm variant."""
    out = {}
    for c in checks:
        d = c.get("data", {}) if isinstance(c, dict) else c.data
        name = c.get("name") if isinstance(c, dict) else c.name
        passed = c.get("passed") if isinstance(c, dict) else c.passed
        if name == FEASIBLE and passed and d and d.get("pose"):
            out[str(d["stage"])] = dict(d["pose"])
    return out


def apply_pose_variants(stages: list, variants: dict[str, dict]) -> list:
    """Stages with each listed stage's ``target`` extended by its palm variant (``yaw``/``pitch`` keys)."""
    out = []
    for st in stages:
        v = variants.get(st.name)
        if v and isinstance(st.target, dict):
            st = st.model_copy(update={"target": {**st.target, **v}})
        out.append(st)
    return out


def refined_stages(stages: list, result) -> list:
    """``stages`` with the palm variants that the last refine round's feasibility checks needed (``result``: a
    refine result with ``rounds``)."""
    if not result.rounds or not stages:
        return list(stages)
    return apply_pose_variants(list(stages), pose_variants(result.rounds[-1].get("checks", [])))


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
    out = out[:MAX_CANDIDATES]
    if articulated:  # a part that opens toward the robot can bring its handle too close to the base
        for dd in FARTHER_M:
            out.append((float(rel[0] / dist * dd), float(rel[1] / dist * dd), 0.0))
    return out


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
