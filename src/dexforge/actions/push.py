"""push: slide a free object along the table to the destination without lifting it.

(Pushing an articulated part shut is ``close``: the decomposer maps "push the drawer" there.) The prior
translates the palm at table height (no lift); the ``height`` term penalises any rise.
"""

from __future__ import annotations

from dexforge.actions._carry import CarryAction
from dexforge.actions.base import StepContext, register


@register
class Push(CarryAction):
    name = "push"
    words = ("push", "slide", "shove")
    summary = "slide a free object along the table to the destination without lifting it"
    carry_lift = 0.0

    def height_term(self, f) -> str:
        return "-torch.abs(h).clamp(max=0.3)"

    def decompose(self, ctx: StepContext) -> dict:
        return {"method": "RL", "control_joint": "arm",
                "success": f"the {ctx.word} is within 0.10 m of the {(ctx.target or 'goal').replace('_', ' ')} "
                           "without being lifted"}
