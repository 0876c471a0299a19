"""Shared by move, place and push: the object travels horizontally to a destination.

Reward terms: fingertips near and touching the object, horizontal distance to the goal (coarse and fine), and
a height term the action chooses (carried: rise; pushed: stay on the table). The prior lifts (``carry_lift``
m; 0 for a push) then translates the palm by the object's offset to the goal, the hand holding its grip.
"""

from __future__ import annotations

import numpy as np

from dexforge.actions.base import Action, ActionConfig
from dexforge.actions.codegen import DEFAULT_PUSH, dest_expr
from dexforge.actions.goals import (
    CARRY_LIFT,
    CARRY_SPEED,
    FREE_SQUEEZE,
    dest_point,
    goal_kind,
    horizontal_offset,
    object_point,
    stage_goal,
)
from dexforge.control import primitives as P
from dexforge.control.segments import PlanSegment

SUNK = 0.1
"""Metres below its start at which a carried object counts as dropped off the table (fail)."""
CARRY_WEIGHTS = {"tips": 0.3, "touch": 0.3, "to_goal": 1.5, "to_goal_fine": 0.5, "height": 0.5, "action": 0.01}


def lift_goal(sim, w: int, rs) -> tuple[np.ndarray, np.ndarray]:
    """Palm goal of a carry's ``lift`` segment in world ``w``: straight up by :data:`CARRY_LIFT`; into a drawer
    (target ``inside``) up to the carry target's height when that is higher, so the carry that follows is a
    horizontal line."""
    from dexforge.control.targets import resolve_target_pose

    rise = CARRY_LIFT
    if rs.target.get("inside"):
        point, _ = resolve_target_pose(sim.scene, sim.world_data(w), rs.target)
        rise = max(rise, float(point[2] - sim.object_pos(rs.facts.object)[w, 2]))
    return sim.palm_pos[w] + np.array([0.0, 0.0, rise]), sim.palm_quat[w].copy()


INTO_DRAWER_STEPS = 150
"""Control steps of the Cartesian carry over an open drawer (the line takes 60 %: ~0.3 m in 4.5 s). A planned
carry there (store on ``ur10e_shadow``) swung the arm up to 1.8 m in 2 of 4 worlds (470 control steps); every
world of a batch waits for its longest plan, and the held rubik cube creeps out of the still hand (contact force
98 -> 0 N over 800 steps): move 0-1/4. Lifted to the target height first, the line is horizontal, above the
chest."""


class CarryAction(Action):
    """Base of move / place / push."""

    uses_dest = True
    carries = True
    obs_goal = True
    carry_lift: float = CARRY_LIFT
    """Metres the prior lifts before translating."""
    default_offset: tuple[float, float, float] = DEFAULT_PUSH
    """World offset (m) of the goal from the object's start when no destination is named."""
    min_tol: float = 0.04
    """Smallest horizontal success tolerance (m)."""

    def default_config(self) -> ActionConfig:
        return ActionConfig(weights=dict(CARRY_WEIGHTS), schedule_steps=150)

    def height_term(self, f) -> str:
        """Expression of the ``height`` term from ``h`` (rise above the start, [N])."""
        return "h.clamp(-0.1, 0.1)"

    def extra_success(self, f) -> str:
        return ""

    def terms_source(self, f) -> str:
        o = repr(f.object)
        return (
            f"    goal = {dest_expr(f, self.default_offset)}\n"
            f"    obj = env.object_pos({o})\n"
            "    dxy = torch.linalg.norm(obj[:, :2] - goal[:, :2], dim=-1)\n"
            f"    h = obj[:, 2] - env.start_object_pos({o})[:, 2]\n"
            "    return {'tips': 1 - torch.tanh(10 * tip_d), 'touch': n_touch / 5.0,\n"
            "            'to_goal': 1 - torch.tanh(5 * dxy), 'to_goal_fine': 1 - torch.tanh(25 * dxy),\n"
            f"            'height': {self.height_term(f)},\n"
            "            'action': act}\n"
        )

    def success_source(self, f) -> str:
        o = repr(f.object)
        return (
            f"    goal = {dest_expr(f, self.default_offset)}\n"
            f"    obj = env.object_pos({o})\n"
            "    dxy = torch.linalg.norm(obj[:, :2] - goal[:, :2], dim=-1)\n"
            f"    ok = dxy < {max(f.distance, self.min_tol)}\n"
            + self.extra_success(f)
            + f"    bad = bad | (obj[:, 2] < env.start_object_pos({o})[:, 2] - {SUNK})\n"
        )

    def _prior(self, sim, rs, f, cfg, squeeze):
        pt = None if f.joint is None else object_point(f)
        lift = P.Lift(sim, self.carry_lift, cfg, point_fn=pt, squeeze=squeeze)
        move = P.Translate(sim, horizontal_offset(dest_point(rs, f, self.default_offset), f.object), cfg,
                           point_fn=pt)
        return P.Sequence(sim, [lift, move], [cfg.move_steps + 10, cfg.move_steps + 10], cfg)

    def prior(self, sim, rs, f, init_q, cfg):
        return self._prior(sim, rs, f, cfg, FREE_SQUEEZE)

    def generic_prior(self, sim, rs, f, init_q, cfg):
        return self._prior(sim, rs, f, cfg, None)

    def plan_segments(self, rs) -> list[PlanSegment]:
        if goal_kind(rs) != "carry":
            return super().plan_segments(rs)
        held = [str(rs.facts.object)]
        # free objects: the hand holds its grasp targets while carried (closing further made it slip)
        pt = None if rs.facts.joint is None else object_point(rs.facts)
        sq, speed = (FREE_SQUEEZE, CARRY_SPEED) if pt is None else (0.0, None)
        # the straight lift also ignores the destination: grasping the block beside the book, the
        # ur10e_shadow forearm rests 4 mm into the book, and every lift plan was refused as starting in
        # collision (stack: move 1/16 with the grasp prior; the carry segment still checks the destination)
        lift_ignore = held + ([str(rs.facts.dest)] if rs.facts.dest else [])
        lift = PlanSegment(lambda sim, w: lift_goal(sim, w, rs), lift_ignore, "lift", pt, pre_steps=15, squeeze=sq,
                           max_joint_speed=speed)
        if rs.target.get("inside"):  # over an open drawer: a slow horizontal palm line (INTO_DRAWER_STEPS)
            return [lift, PlanSegment(lambda sim, w: stage_goal(sim, w, rs), held, "carry", cartesian=True,
                                      cartesian_steps=INTO_DRAWER_STEPS)]
        return [lift, PlanSegment(lambda sim, w: stage_goal(sim, w, rs), held, "carry", pt, squeeze=sq,
                                  max_joint_speed=speed)]
