"""place: put the held object down on / in the destination (an RL stage; ``release`` then opens the hand).

Success: within the horizontal tolerance of the destination and slow (< ``SETTLED`` m/s).
"""

from __future__ import annotations

from dexforge.actions._carry import CarryAction
from dexforge.actions.base import StepContext, register

SETTLED = 0.2
"""Object speed (m/s) under which a placed object counts as set down."""


@register
class Place(CarryAction):
    name = "place"
    words = ("place", "put", "set down", "drop")
    summary = "set the held object down on or in the destination"

    def extra_success(self, f) -> str:
        return f"    ok = ok & (torch.linalg.norm(env.object_linvel({f.object!r}), dim=-1) < {SETTLED})\n"

    def decompose(self, ctx: StepContext) -> dict:
        dest = (ctx.target or "goal").replace("_", " ")
        return {"method": "RL", "control_joint": "both",
                "success": f"the {ctx.word} is within 0.04 m of the {dest} and at rest"}
