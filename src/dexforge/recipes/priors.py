"""Per-stage palm goals, motion-plan segments and primitive priors of a generated task.

One stage, three views of the same intent:

* :func:`stage_goal` -- the palm pose the stage should end at, per world (the ``target_pos/quat`` the
  generated reward and success code see). Approach stages before a grasp end at the **grasp pose**
  (:func:`~dexforge.control.primitives.grasp_pose`: fingers around the object or handle), not at the
  decomposer's pre-grasp point; carry stages (``move``/``place`` with a target) end with the held object at
  the target point (palm goal = palm + target point - object).
* :func:`plan_segments` -- the motion-planning version: collision-checked plan to a stand-off
  (``STANDOFF`` m back along the palm normal), then a straight final approach that may touch the object
  (``ignore_objects=[obj]``); carrying: lift straight up, then move, both ignoring the held object.
* :func:`primitive_for` -- the prior of an RL stage (every mode builds one, so the ablation is fair):
  approach / grasp synergy / lift / lift-then-translate / release / arc about the hinge / rotate / press;
  ``no_subgoal`` chains the stage primitives on a fixed time schedule (:func:`task_sequence`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from dexforge.control import primitives as P

STANDOFF = 0.08
"""Metres between the collision-checked pre-grasp pose and the grasp pose (along the palm normal)."""
CARRY_LIFT = 0.12
"""Metres a carry stage lifts the held object before moving it."""
CARRY_SPEED = 0.3
"""Peak arm joint speed (rad/s) while a free object is carried (lift and move segments)."""
PRIOR_PLAN_SPEED = 1.5
"""Peak arm joint speed (rad/s) of the planned path in :class:`PlannedApproach` (the motion-planning mode uses
the planner's 1 rad/s; an RL episode has 200 control steps, and at 1 rad/s the bottle's plan + line ended at
step 155-194)."""
FREE_SQUEEZE = 0.1
"""Radians the closed-ish finger joints move further while a free object is lifted or carried (continuing
the closing synergy instead made the thumb slide off the bottle during the lift, docs/policy.md)."""


@dataclass
class PlanSegment:
    """One planned motion of a motion-planning stage."""

    goal: Callable[[object, int], tuple[np.ndarray, np.ndarray]]
    """``goal(sim, world) -> (pos [3], quat [4])``: the palm pose, evaluated when the segment starts."""
    ignore_objects: list[str] = field(default_factory=list)
    """Objects the collision check ignores (final approach, held object)."""
    name: str = ""
    squeeze_point: Callable[[object], np.ndarray] | None = None
    """``sim -> [N, 3]``: a held object's point; while the segment runs the hand keeps closing around it
    (grasp synergy, :func:`~dexforge.control.primitives.closing_posture`) instead of holding its targets."""
    pre_steps: int = 0
    """Control steps the arm holds at the start (the grip builds up before a held object is lifted)."""
    cartesian: bool = False
    """Execute as a straight palm line (position + slerped orientation) tracked by
    :class:`~dexforge.control.primitives.PalmController` instead of a planned joint-space path: the final
    approach, where a joint-space straight line sweeps the hand through the object."""
    cartesian_steps: int = 60
    """Control steps of a Cartesian segment (the line takes 60 % of them, the rest settles)."""
    max_joint_speed: float | None = None
    """Peak arm joint speed (rad/s) of the planned trajectory; None: the planner default (1 rad/s). Carrying a
    free object uses ``CARRY_SPEED``: at 1 rad/s the palm moved at ~0.4 m/s and flung the apple out of a
    3-finger grip (docs/policy.md)."""
    squeeze: float = 0.0
    """Radians every closed-ish hand joint moves further (from its range centre) while the segment runs, ramped
    in over the ``pre_steps``: a held free object's grip. A stage restored from the grasp's end states starts
    with the hand targets at the measured angles (no grip force at all), so holding them drops the object."""


def _goal_kind(rs) -> str:
    a = rs.facts.action
    if not rs.target:
        return "none"
    if a == "approach":
        return "grasp" if getattr(rs, "pregrasp", True) else "pose"
    if a in ("move", "place", "push") and rs.facts.object and rs.facts.object != rs.target.get("object"):
        return "carry"
    return "pose"


def _grasp_target(rs) -> dict:
    tgt = dict(rs.target)
    if rs.facts.joint is not None and "handle" not in tgt:
        tgt["handle"] = rs.facts.joint
    return tgt


def stage_goal(sim, world: int, rs) -> tuple[np.ndarray, np.ndarray]:
    """Palm goal (pos [3], quat [4]) of stage ``rs`` in ``world`` from the world's current state."""
    from dexforge.control.targets import resolve_target_pose

    kind = _goal_kind(rs)
    if kind == "grasp":
        return P.grasp_pose(sim, world, _grasp_target(rs))
    if kind == "carry":
        point, _ = resolve_target_pose(sim.scene, sim.world_data(world), rs.target)
        obj = sim.object_pos(rs.facts.object)[world]
        return sim.palm_pos[world] + point - obj, sim.palm_quat[world].copy()
    return resolve_target_pose(sim.scene, sim.world_data(world), rs.target)


def plan_segments(rs) -> list[PlanSegment]:
    """The planned motions of motion-planning stage ``rs`` (see the module docstring)."""
    kind = _goal_kind(rs)
    obj = rs.target.get("object") if rs.target else None
    if kind == "grasp":
        tgt = _grasp_target(rs)
        return [PlanSegment(lambda sim, w: P.grasp_pose(sim, w, tgt, standoff=STANDOFF), [], "standoff"),
                PlanSegment(lambda sim, w: P.grasp_pose(sim, w, tgt), [str(obj)], "final_approach", cartesian=True)]
    if kind == "carry":
        held = [str(rs.facts.object)]
        # free objects: the hand holds its grasp targets while carried (closing further made it slip)
        pt = None if rs.facts.joint is None else _object_point(rs.facts)
        sq, speed = (FREE_SQUEEZE, CARRY_SPEED) if pt is None else (0.0, None)
        return [PlanSegment(lambda sim, w: (sim.palm_pos[w] + np.array([0.0, 0.0, CARRY_LIFT]), sim.palm_quat[w].copy()),
                            held, "lift", pt, pre_steps=15, squeeze=sq, max_joint_speed=speed),
                PlanSegment(lambda sim, w: stage_goal(sim, w, rs), held, "carry", pt, squeeze=sq,
                            max_joint_speed=speed)]
    return [PlanSegment(lambda sim, w: stage_goal(sim, w, rs), [], "goal")]


# ---------------------------------------------------------------------------------------------- priors


def _object_point(facts) -> Callable[[object], np.ndarray]:
    """``sim -> [N, 3]``: the point the hand works on (handle, activation site or object centre)."""
    o = facts.object
    if facts.action == "press":
        return lambda sim: sim.site_pos(o, "activation")
    if facts.joint is not None:
        return lambda sim: sim.handle_pos(o, facts.joint)
    zoff = 0.5 * facts.object_size[2] if facts.object_size else 0.03
    return lambda sim: sim.object_pos(o) + np.array([0.0, 0.0, zoff])


def _articulation_goal(facts) -> float:
    """Joint value (rad / m) the arc primitive drives toward: 40 % of the range past the success fraction,
    within the range (the handle lags the palm)."""
    lo, hi = facts.joint_range or (0.0, 1.0)
    if facts.action == "open":
        return float(min(hi, lo + max(facts.open_fraction, 0.0) * (hi - lo) + 0.4 * (hi - lo)))
    return float(max(lo, lo + min(facts.open_fraction, 1.0) * (hi - lo) - 0.4 * (hi - lo)))


def primitive_for(sim, rs, init_q: np.ndarray, cfg: P.PrimitiveConfig | None = None) -> P.Primitive:
    """The primitive prior of stage ``rs`` (a :class:`~dexforge.recipes.gendexhand.RunStage`) on ``sim``.

    ``init_q`` [J]: the scene's initial joint targets (the open hand of ``release``).
    """
    f = rs.facts
    if f.actions:  # whole-task stage (no_subgoal)
        return task_sequence(sim, rs, init_q, cfg)
    return _single(sim, rs, f, init_q, cfg)


def _single(sim, rs, f, init_q, cfg):
    a = f.action
    cfg = cfg or P.PrimitiveConfig()
    if a == "approach":
        if rs is not None and rs.target:
            return PlannedApproach(sim, rs, cfg)
        return P.Hold(sim, cfg)
    if a == "grasp":
        if f.joint is None:  # free object: thumb first, no little-finger cupping
            cfg = P.PrimitiveConfig(**{**cfg.__dict__, **P.FREE_GRASP})
        return P.Grasp(sim, _object_point(f), cfg)
    if a == "lift":
        if f.joint is None:  # free object: hold the grasp's targets, a slight squeeze (closing on tips it)
            return P.Lift(sim, f.lift_height + 0.04, cfg, squeeze=FREE_SQUEEZE)
        return P.Lift(sim, f.lift_height + 0.04, cfg, point_fn=_object_point(f))
    if a in ("move", "place", "push"):
        dest = _dest_point(sim, rs, f)

        def offset(s):
            d = dest(s) - s.object_pos(f.object)
            d[:, 2] = 0.0
            return d

        pt = None if f.joint is None else _object_point(f)
        lift = P.Lift(sim, CARRY_LIFT if a != "push" else 0.0, cfg, point_fn=pt, squeeze=FREE_SQUEEZE)
        return P.Sequence(sim, [lift, P.Translate(sim, offset, cfg, point_fn=pt)], [cfg.move_steps + 10, cfg.move_steps + 10], cfg)
    if a == "release":
        return P.Release(sim, init_q, cfg)
    if a in ("open", "close"):
        return P.Articulate(sim, f.object, f.joint, None, P.PrimitiveConfig(**{**cfg.__dict__, "move_steps": 120}),
                            point_fn=_object_point(f), goal_q=_articulation_goal(f))
    if a == "rotate":
        return P.Rotate(sim, f.angle + 0.2, cfg, point_fn=_object_point(f))
    if a == "press":
        return P.Press(sim, _object_point(f), cfg)
    return P.Hold(sim, cfg)


def _dest_point(sim, rs, f) -> Callable[[object], np.ndarray]:
    from dexforge.control.targets import resolve_target_pose

    if rs is not None and rs.target:
        tgt = rs.target
        return lambda s: np.stack([resolve_target_pose(s.scene, s.world_data(w), tgt)[0] for w in range(s.num_envs)])
    if f.dest is not None:
        return lambda s: s.object_pos(f.dest)
    return lambda s: s.object_pos(f.object) + np.array([0.12, 0.0, 0.0])


def _goals(sim, ids: np.ndarray, rs) -> tuple[np.ndarray, np.ndarray]:
    pos, quat = np.zeros((len(ids), 3)), np.zeros((len(ids), 4))
    for j, w in enumerate(ids):
        pos[j], quat[j] = stage_goal(sim, int(w), rs)
    return pos, quat


class PlannedApproach(P.Primitive):
    """Approach prior of RL stages: what the motion-planning mode does, as a prior the residual refines.

    Per world, at each episode start: a collision-checked joint-space plan to the stand-off
    (``STANDOFF`` m back from the grasp pose; one plan per distinct start state, cached), executed at the
    control rate, ``settle`` steps, then the straight palm line into the grasp pose (``line_steps``, palm
    tracking with an integral term). Stages whose goal is not a grasp pose plan straight to their goal. A world
    whose plan fails falls back to :class:`~dexforge.control.primitives.Approach` (straight palm line).

    Why not the straight palm line alone: from the scene's start posture the damped least-squares path to the
    bottle's side grasp drives the arm's wrist_1 link onto the table and stalls 4.5-5 cm short of the grasp
    pose (success needs 3 cm), on every world (docs/policy.md, ``freeze_dofs``).
    """

    uses_arm = True

    def __init__(self, sim, rs, cfg=None, *, settle: int = 5, line_steps: int = 36):
        super().__init__(sim, cfg)
        from dataclasses import replace

        self.rs, self.settle, self.line_steps = rs, int(settle), int(line_steps)
        self.grasp = _goal_kind(rs) == "grasp"
        n = sim.num_envs
        self.paths: list[np.ndarray | None] = [None] * n  # per world [T, A] arm targets of its plan
        self._cache: dict[bytes, np.ndarray | None] = {}
        self.fallback = P.Approach(sim, self.cfg, goal_fn=lambda s, ids: _goals(s, ids, rs), standoff=STANDOFF)
        self.line = P.Approach(sim, replace(self.cfg, move_steps=max(1, int(0.6 * line_steps)), integral=0.15))
        self.goal = (np.zeros((n, 3)), np.zeros((n, 4)))

    def _plan(self, w: int) -> np.ndarray | None:
        from dexforge.control.motion_planning import PlannerConfig, PlanningError, plan_to_pose

        sim = self.sim
        key = np.round(np.concatenate([sim.robot_qpos[w], *[sim.object_pos(o)[w] for o in sim.object_names]]),
                       3).tobytes()
        if key not in self._cache:
            if self.grasp:
                pos, quat = P.grasp_pose(sim, w, _grasp_target(self.rs), standoff=STANDOFF)
            else:
                pos, quat = stage_goal(sim, w, self.rs)
            try:
                self._cache[key] = plan_to_pose(sim.scene, sim.world_data(w), pos, quat,
                                                config=PlannerConfig(max_joint_speed=PRIOR_PLAN_SPEED),
                                                target_desc=f"prior of {self.rs.name}").positions
            except PlanningError:
                self._cache[key] = None
        return self._cache[key]

    def _reset(self, ids):
        self.fallback.reset(ids)
        for w in ids:
            self.paths[int(w)] = self._plan(int(w))
            self.goal[0][w], self.goal[1][w] = stage_goal(self.sim, int(w), self.rs)

    def _targets(self):
        out = self.fallback.targets()  # [N, J] (worlds without a plan)
        line_t = np.full(self.sim.num_envs, -1)  # [N] steps into the palm line (-1: not there)
        for w, path in enumerate(self.paths):
            if path is None:
                continue
            t = int(self.t[w])
            if t < len(path) + self.settle or not self.grasp:
                out[w] = self.start_q[w]
                out[w, self.arm] = path[min(t, len(path) - 1)]
            else:
                line_t[w] = t - len(path) - self.settle
        start = np.flatnonzero(line_t == 0)
        if len(start):
            self.line.reset(start)
            self.line.set_goal(self.goal[0][start], self.goal[1][start], start)
        rows = line_t >= 0
        if rows.any():
            out[rows] = self.line.targets()[rows]
        return out


STEPS = {"approach": 120, "grasp": 60, "lift": 70, "move": 150, "place": 150, "push": 150, "release": 35,
         "open": 140, "close": 140, "rotate": 80, "press": 70}
"""Control steps each sub-action gets in the ``no_subgoal`` schedule (scaled down to fit the episode)."""


def task_sequence(sim, rs, init_q, cfg=None) -> P.Sequence:
    """``no_subgoal`` prior: every sub-stage's primitive on a fixed schedule within ``rs.episode_steps``."""
    from dexforge.rewards.stage_info import StageFacts

    subs = getattr(rs, "substages", None) or [None] * len(rs.facts.actions)
    parts, steps = [], []
    for d, sub in zip(rs.facts.actions, subs, strict=True):
        f = StageFacts(**{k: v for k, v in d.items() if k != "actions"})
        parts.append(_single(sim, sub, f, init_q, cfg))
        steps.append(STEPS.get(f.action, 60))
    total = sum(steps)
    if total > rs.episode_steps:
        steps = [max(1, int(s * rs.episode_steps / total)) for s in steps]
    return P.Sequence(sim, parts, steps, cfg)
