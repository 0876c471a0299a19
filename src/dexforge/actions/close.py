"""close: push an articulated part shut (within ``open_fraction`` of closed; default 5 %).

The decomposer approaches the open part from the robot's side (the pre-grasp pose in front of the handle) and
does not grasp it: the palm pushes the part back along its motion. The tuned prior is
:class:`PushShut`: the palm follows the part's arc / slide axis toward the closed end, by the part's remaining
travel **plus** the gap between the palm and the handle along that motion (a drawer 19.6 cm open, the palm
8 cm in front of its handle: following the joint alone left it ~8 cm open, 0/8 worlds).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dexforge.actions._articulate import ARC_STEPS, ArticulateAction
from dexforge.actions.base import StepContext, register
from dexforge.control import primitives as P

CLOSED_FRACTION = 0.05
"""Fraction of the range under which the part counts as closed when the sentence gives no percentage."""
PUSH_MARGIN = 0.02
"""Metres the palm goes past the handle's closed position (it presses the part against its stop)."""


class PushShut(P.Articulate):
    """:class:`~dexforge.control.primitives.Articulate` toward the closed end, with the travel extended by the
    palm-to-handle gap along the closing motion (slide joints: metres; hinges: that gap as an angle at the
    handle's radius) plus :data:`PUSH_MARGIN`."""

    def __init__(self, sim, obj: str, joint: str, cfg, *, point_fn, goal_q: float):
        super().__init__(sim, obj, joint, None, cfg, point_fn=point_fn, goal_q=goal_q)
        self.handle_fn = point_fn

    def _reset(self, ids):
        super()._reset(ids)
        ids = np.asarray(ids, dtype=np.int64)
        handle = self.handle_fn(self.sim)[ids]  # [n, 3]
        palm = self.sim.palm_pos[ids]  # [n, 3]
        sign = np.sign(self.travel[ids])  # [n] closing direction in joint units
        if self.hinge:
            arm = handle - self.anchor[ids]  # [n, 3]
            per_unit = np.maximum(np.linalg.norm(arm, axis=-1), 0.05)  # [n] handle metres per radian
            move = np.cross(self.axis[ids], arm) * sign[:, None] / per_unit[:, None]  # [n, 3] unit handle velocity
        else:
            per_unit = np.ones(len(ids))  # [n] a slide moves the handle one metre per joint unit
            move = self.axis[ids] * sign[:, None]  # [n, 3] world direction the handle moves while closing
        gap = np.clip(((handle - palm) * move).sum(-1), 0.0, None)  # [n] palm-to-handle gap along the motion
        self.travel[ids] += sign * (gap + PUSH_MARGIN) / per_unit


@register
class Close(ArticulateAction):
    name = "close"
    words = ("close", "shut")
    summary = "push an articulated part shut"
    closing = True

    def parse(self, f, success, numbers) -> None:
        super().parse(f, success, numbers)
        if numbers["percent"] is None:
            f.open_fraction = CLOSED_FRACTION

    def prior(self, sim, rs, f, init_q, cfg):
        from dexforge.actions.goals import object_point

        return PushShut(sim, f.object, f.joint, replace(cfg, move_steps=ARC_STEPS), point_fn=object_point(f), goal_q=self.goal_q(f))

    def control_mode(self, ctx: StepContext) -> str:
        return "arm"

    def decompose(self, ctx: StepContext) -> dict:
        return {"method": "RL", "control_joint": "arm",
                "success": f"{ctx.handle_joint or 'the joint'} of the {ctx.word} is within 5% of closed"}
