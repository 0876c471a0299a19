"""approach: bring the palm to the stage's target pose (before a grasp: the grasp pose itself).

Motion-planning by default (an approach after other steps, target ``from_home``, first plans the arm back to
its home joints, :func:`home_goal`; then a collision-checked plan to a stand-off ``STANDOFF`` m back along the palm normal, then a straight Cartesian line
into the grasp pose that may touch the object). As an RL prior the same plan
runs per world (:class:`PlannedApproach`); the generic prior is the straight palm line alone.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from dexforge.actions.base import Action, ActionConfig, StepContext, register
from dexforge.actions.goals import STANDOFF, goal_kind, grasp_target, stage_goal, stage_goals
from dexforge.control import primitives as P
from dexforge.control.segments import PlanSegment

PRIOR_PLAN_SPEED = 1.5
"""Peak arm joint speed (rad/s) of the planned path in :class:`PlannedApproach` (the motion-planning mode uses
the planner's 1 rad/s; an RL episode has 200 control steps, and at 1 rad/s the bottle's plan + line ended at
step 155-194)."""
PREGRASP_OFFSET = 0.08
"""Metres in front of a handle (toward the robot) of the decomposer's pre-grasp point."""
TOP_CLEARANCE = 0.10
"""Metres above a free object's top of the decomposer's pre-grasp point (top approach)."""
PRESS_CLEARANCE = 0.10
"""Metres above a button's activation site of the approach before a press (palm down; no grasp first)."""
TALL_RATIO = 1.5
"""A free object taller than this times its footprint is approached from the side."""
HOME_STEPS = 5
"""An approach after other steps (target ``from_home``: the decomposer sets it on a free object's approach that is
not the first step) first brings the arm back to its home joint configuration in this many planned segments
(:func:`home_goal`). The segments' goals are palm poses; each is the palm pose of the next point on the
joint-space line to home, close enough to the current configuration that the IK (seeded there) lands on it.
Why: after the drawer was pulled and let go, the IK to the rubik cube's stand-off returned a configuration
(elbow flipped, shoulder turned ~3.5 rad) whose wrist_1 link hit the table on the final line down, 4 cm above
the grasp pose (store on ``ur10e_shadow``: approach 0/16 from the bench run's start states); one segment to the
home palm pose kept the arm's branch (16/16 from one set of start states, 0/16 from the bench's)."""


CLEAR_RISE = 0.15
"""Metres the palm rises straight up before the arm goes home (segment ``clear``): the joint-space line home from
the let-go drawer handle passed the fingers through the drawer (home segment IK ``collides``, 12/16)."""


def clear_goal(sim, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Goal of the ``clear`` segment: the palm :data:`CLEAR_RISE` straight up, same orientation."""
    return sim.palm_pos[w] + np.array([0.0, 0.0, CLEAR_RISE]), sim.palm_quat[w].copy()


def home_goal(k: int, steps: int = HOME_STEPS):
    """Goal of home segment ``k`` (1-based, of ``steps``): ``(sim, w) -> (pos [3], quat [4])``, the palm pose at
    the configuration ``1 / (steps - k + 1)`` of the way from the arm's current joints to its home joints
    (segment ``steps``: home itself)."""

    def goal(sim, w: int) -> tuple[np.ndarray, np.ndarray]:
        import mujoco

        lay = sim.layout
        arm = np.asarray(lay.groups["arm"], dtype=np.int64)
        d = sim.world_data(w)
        adr = lay.qpos_adr[arm]
        home = lay.init_qpos[adr]
        q = d.qpos[adr].copy()
        d.qpos[adr] = q + (home - q) / float(steps - k + 1)
        mujoco.mj_kinematics(sim.model, d)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, d.site_xmat[lay.palm_site_id])
        return d.site_xpos[lay.palm_site_id].copy(), quat / np.linalg.norm(quat)

    return goal


@register
class Approach(Action):
    name = "approach"
    words = ("approach", "reach", "go to", "move to the", "pre-grasp")
    summary = "bring the palm to a pose at the object (the grasp pose when a grasp follows)"
    prior_moves_arm = True

    def default_config(self) -> ActionConfig:
        return ActionConfig(weights={"reach": 1.0, "reach_fine": 0.5, "orient": 0.3, "action": 0.01},
                            method="motion_planning", control_mode="arm", schedule_steps=120)

    def terms_source(self, f) -> str:
        return (
            "    if env.has_target:\n"
            "        d = torch.linalg.norm(env.palm_pos - env.target_pos, dim=-1)\n"
            "        dq = (env.palm_quat * env.target_quat).sum(-1).abs().clamp(1e-8, 1 - 1e-8)\n"
            "        ang = 2 * torch.arccos(dq)\n"
            "    else:\n"
            "        d = palm_d\n"
            "        ang = torch.zeros_like(d)\n"
            "    return {'reach': 1 - torch.tanh(5 * d), 'reach_fine': 1 - torch.tanh(30 * d),\n"
            "            'orient': 1 - ang / math.pi, 'action': act}\n"
        )

    def success_source(self, f) -> str:
        tol_ang = min(f.angle, 0.5236) if f.angle < 1.5 else 0.2618
        return (
            "    if env.has_target:\n"
            "        d = torch.linalg.norm(env.palm_pos - env.target_pos, dim=-1)\n"
            "        dq = (env.palm_quat * env.target_quat).sum(-1).abs().clamp(1e-8, 1 - 1e-8)\n"
            f"        ok = (d < {f.distance}) & (2 * torch.arccos(dq) < {tol_ang:.4f})\n"
            "    else:\n"
            f"        ok = palm_d < {max(f.distance, 0.08)}\n"
        )

    def prior(self, sim, rs, f, init_q, cfg):
        if rs is not None and rs.target:
            return PlannedApproach(sim, rs, cfg)
        return P.Hold(sim, cfg)

    def generic_prior(self, sim, rs, f, init_q, cfg):
        if rs is not None and rs.target:
            return P.Approach(sim, cfg, goal_fn=lambda s, ids: stage_goals(s, ids, rs))
        return P.Hold(sim, cfg)

    def plan_segments(self, rs) -> list[PlanSegment]:
        if goal_kind(rs) == "grasp":
            tgt = grasp_target(rs)
            obj = rs.target.get("object")
            home = ([PlanSegment(clear_goal, [], "clear")]
                    + [PlanSegment(home_goal(k), [], f"home{k}") for k in range(1, HOME_STEPS + 1)]
                    if rs.target.get("from_home") else [])
            return home + [PlanSegment(lambda sim, w: P.grasp_pose(sim, w, tgt, standoff=STANDOFF), [], "standoff"),
                           PlanSegment(lambda sim, w: P.grasp_pose(sim, w, tgt), [str(obj)], "final_approach",
                                       cartesian=True)]
        return super().plan_segments(rs)

    def decompose(self, ctx: StepContext) -> dict:
        st = {"method": "motion_planning", "control_joint": "arm"}
        if ctx.next_verb == "press" and ctx.info.get("kind") == "functional":
            st["target"] = {"object": ctx.object, "site": "activation", "offset": [0.0, 0.0, PRESS_CLEARANCE],
                            "approach": "top"}
            st["success"] = (f"palm within 0.03 m and 15 degrees of the pose {PRESS_CLEARANCE:.2f} m above the "
                             f"{ctx.word} button")
        elif ctx.handle_joint and ctx.articulated:
            base = ctx.robot.get("base_pos", [-0.5, 0.0, 0.0])
            d = [base[0] - ctx.pos[0], base[1] - ctx.pos[1]]
            n = math.hypot(*d) or 1.0
            st["target"] = {"object": ctx.object, "handle": ctx.handle_joint,
                            "offset": [round(PREGRASP_OFFSET * d[0] / n, 3), round(PREGRASP_OFFSET * d[1] / n, 3), 0.0],
                            "approach": "front"}
            st["success"] = f"palm within 0.03 m of the pre-grasp pose 0.08 m in front of the {ctx.word} handle"
        else:
            tall = ctx.size[2] > TALL_RATIO * max(ctx.size[0], ctx.size[1])
            st["target"] = ({"object": ctx.object, "anchor": "center", "offset": [0.0, 0.0, 0.0], "approach": "side"}
                            if tall else
                            {"object": ctx.object, "anchor": "top", "offset": [0.0, 0.0, TOP_CLEARANCE],
                             "approach": "top"})
            if ctx.index > 0:  # after other steps (store: the drawer): back to the home palm pose first
                st["target"]["from_home"] = True
            st["success"] = f"palm within 0.03 m and 15 degrees of the pre-grasp pose at the {ctx.word}"
        return st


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
        self.rs, self.settle, self.line_steps = rs, int(settle), int(line_steps)
        self.grasp = goal_kind(rs) == "grasp"
        n = sim.num_envs
        self.paths: list[np.ndarray | None] = [None] * n  # per world [T, A] arm targets of its plan
        self._cache: dict[bytes, np.ndarray | None] = {}
        self.fallback = P.Approach(sim, self.cfg, goal_fn=lambda s, ids: stage_goals(s, ids, rs), standoff=STANDOFF)
        self.line = P.Approach(sim, replace(self.cfg, move_steps=max(1, int(0.6 * line_steps)), integral=0.15))
        self.goal = (np.zeros((n, 3)), np.zeros((n, 4)))

    def _plan(self, w: int) -> np.ndarray | None:
        from dexforge.control.motion_planning import PlannerConfig, PlanningError, plan_to_pose

        sim = self.sim
        key = np.round(np.concatenate([sim.robot_qpos[w], *[sim.object_pos(o)[w] for o in sim.object_names]]),
                       3).tobytes()
        if key not in self._cache:
            if self.grasp:
                pos, quat = P.grasp_pose(sim, w, grasp_target(self.rs), standoff=STANDOFF)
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
