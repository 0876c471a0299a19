"""push: slide a free object along the table to the destination without lifting it.

(Pushing an articulated part shut is ``close``: the decomposer maps "push the drawer" there.) The tuned prior
is a fingertip sweep (:class:`~dexforge.control.primitives.Sweep`: palm down, fingers toward the destination,
fingertips behind the object at ``TIP_HEIGHT`` of its height, then straight to the destination); the generic
prior translates the palm by the object's offset to the destination without lifting (from a pre-grasp above
the object it passes over it). The ``height`` term penalises any rise.
"""

from __future__ import annotations

from dexforge.actions._carry import CarryAction
from dexforge.actions.base import StepContext, register
from dexforge.actions.goals import dest_point, object_box
from dexforge.control import primitives as P

GAP = 0.03
"""Metres between the fingertips and the object's back before the push."""
TIP_HEIGHT = 0.6
"""Fingertip height as a fraction of the object's height during the push."""
SWEEP_STEPS = 180
"""Control steps of the sweep (above the behind point, down, push)."""


@register
class Push(CarryAction):
    name = "push"
    words = ("push", "slide", "shove")
    summary = "slide a free object along the table to the destination without lifting it"
    carry_lift = 0.0

    def height_term(self, f) -> str:
        return "-torch.abs(h).clamp(max=0.3)"

    def prior(self, sim, rs, f, init_q, cfg):
        return P.Sweep(sim, object_box(f.object), dest_point(rs, f, self.default_offset), cfg, steps=SWEEP_STEPS,
                       gap=GAP, tip_height=TIP_HEIGHT)

    def generic_prior(self, sim, rs, f, init_q, cfg):
        return self._prior(sim, rs, f, cfg, None)

    def decompose(self, ctx: StepContext) -> dict:
        return {"method": "RL", "control_joint": "arm",
                "success": f"the {ctx.word} is within 0.10 m of the {(ctx.target or 'goal').replace('_', ' ')} "
                           "without being lifted"}
